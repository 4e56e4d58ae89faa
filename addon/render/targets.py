"""Where a frame draws: the raster and volume layers the passes fill, and the target the
frame ends in -- the renderer's own offscreen one for headless work, or the host's
framebuffer (Blender's viewport) given as a HostTarget. Readback (row 0 = top) is a last,
optional step; each read says how many bytes it brought back."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import moderngl
import numpy as np

from ..gpu.gl_context import GpuContext
from ..strands import _all_finite

Rect = Optional[tuple]   # (x, y, w, h), y up from the bottom row as GL counts; None: everything


def _read(fbo, rect: tuple, components: int, attachment: int, dtype: str = "f4") -> np.ndarray:
    """The rect, row 0 = top: read straight into the array it is returned as, flipped in place.
    A big frame's cost is its image-sized allocations (each page touched once), not the copying:
    at 8192x8192 the former read (bytes, a flipped copy, ``np.nan_to_num``'s copy and masks)
    took 15 s and 7 GB of a 20 s render (llvmpipe); 16384x16384, the largest texture, ~4x that."""
    x, y, w, h = rect
    image = np.empty((h, w, components), np.dtype(dtype))
    fbo.read_into(image, viewport=(x, y, w, h), components=components, attachment=attachment, dtype=dtype)
    _flip_rows(image)
    return image


def _flip_rows(image: np.ndarray) -> None:
    """Reverse the rows of ``image`` in place, about 1 MiB of rows at a time."""
    band = max(1, (1 << 20) // max(image[:1].nbytes, 1))
    top, bottom = 0, len(image)
    while bottom - top > 1:
        n = min(band, (bottom - top) // 2)
        upper = image[top:top + n].copy()
        image[top:top + n] = image[bottom - n:bottom][::-1]
        image[bottom - n:bottom] = upper[::-1]
        top, bottom = top + n, bottom - n


def _finite(image: np.ndarray, nan: float, posinf: float, neginf: float) -> np.ndarray:
    """``image`` with NaN/Inf replaced, in place: one finite test (a dot product, no temporary),
    and the replacement only when it fails (images are nearly always finite)."""
    if not _all_finite(image):
        np.nan_to_num(image, copy=False, nan=nan, posinf=posinf, neginf=neginf)
    return image


def union(a: Rect, b: Rect, size: tuple) -> tuple:
    """The smallest rect holding both (None counts as the whole target)."""
    full = (0, 0, *size)
    a, b = full if a is None else a, full if b is None else b
    if a[2] <= 0 or a[3] <= 0:
        return tuple(b)
    if b[2] <= 0 or b[3] <= 0:
        return tuple(a)
    x0, y0 = min(a[0], b[0]), min(a[1], b[1])
    x1, y1 = max(a[0] + a[2], b[0] + b[2]), max(a[1] + a[3], b[1] + b[3])
    return x0, y0, x1 - x0, y1 - y0


class Readback:
    """Counts the bytes each read brings back to the CPU."""

    def __init__(self):
        self.bytes = 0

    def take(self, fbo, rect: tuple, components: int, attachment: int, dtype: str = "f4") -> np.ndarray:
        """The rect (GL's: y up) of an attachment as ``dtype`` ("f2": half floats, converted by GL)."""
        if rect[2] <= 0 or rect[3] <= 0:
            return np.zeros((0, 0, components), np.dtype(dtype))
        self.bytes += np.dtype(dtype).itemsize * components * rect[2] * rect[3]
        return _read(fbo, rect, components, attachment, dtype)


class FrameTargets:
    """The raster layer. color: RGBA32F premultiplied linear; aux: RGBA32F (camera depth,
    1 - shadow, fragment count, hit) when the frame reads the shadow or fragment AOVs, else
    R32F camera depth alone (a hit is a depth above zero: a quarter of the bandwidth for the
    viewport's frames). Both clear to zero, so 'no hair' needs no special clear value.

    ao (made on first use, only for frames where the ambient occlusion pass ran): R32F
    1 - AO of the nearest fragment, also cleared to zero. The passes that write it draw
    through ``ao_framebuffer`` (color, aux, ao); ``fbo``/``fbo_no_depth`` keep two
    attachments, so programs without an AO output never touch it."""

    def __init__(self, gpu: GpuContext, width: int, height: int, aovs: bool = True):
        ctx = gpu.ctx
        self.size = (int(width), int(height))
        self.kind = "aovs" if aovs else "depth"
        self.aux_components = 4 if aovs else 1
        self.color = ctx.texture(self.size, 4, dtype="f4")
        self.aux = ctx.texture(self.size, self.aux_components, dtype="f4")
        self.depth = ctx.depth_renderbuffer(self.size)
        self.fbo = ctx.framebuffer(color_attachments=[self.color, self.aux], depth_attachment=self.depth)
        self.fbo_no_depth = ctx.framebuffer(color_attachments=[self.color, self.aux])
        self._gpu = gpu
        self.ao = self._ao_fbo = self._ao_fbo_no_depth = self._ao_only = None
        self.ao_written = False

    def clear(self):
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self.ao_written = False

    def ao_framebuffer(self, depth: bool = True):
        """The (color, aux, ao) framebuffer, with or without the depth buffer. The first call
        in a frame clears the ao attachment and marks it written."""
        if self.ao is None:
            ctx = self._gpu.ctx
            self.ao = ctx.texture(self.size, 1, dtype="f4")
            self._ao_only = ctx.framebuffer(color_attachments=[self.ao])
            self._ao_fbo = ctx.framebuffer(color_attachments=[self.color, self.aux, self.ao],
                                           depth_attachment=self.depth)
            self._ao_fbo_no_depth = ctx.framebuffer(color_attachments=[self.color, self.aux, self.ao])
        if not self.ao_written:
            self._ao_only.clear(0.0, 0.0, 0.0, 0.0)
            self.ao_written = True
        return self._ao_fbo if depth else self._ao_fbo_no_depth

    def read(self, names, background_depth: float, readback: Readback) -> dict:
        """The images in ``names`` (color, coverage, depth, shadow, fragments, ao) as numpy;
        NaN or infinity never leaves."""
        full = (0, 0, *self.size)
        images = {}
        if {"color", "coverage"} & set(names):
            color = _finite(readback.take(self.fbo, full, 4, 0), nan=0.0, posinf=65000.0, neginf=0.0)
            images["color"] = color
            images["coverage"] = np.ascontiguousarray(np.clip(color[..., 3], 0.0, 1.0))
        if {"depth", "shadow", "fragments", "ao"} & set(names):
            n = self.aux_components
            aux = _finite(readback.take(self.fbo, full, n, 1), nan=0.0, posinf=0.0, neginf=0.0)
            hit = aux[..., 3] > 0.5 if n == 4 else aux[..., 0] > 0.0
            images["depth"] = np.where(hit, aux[..., 0], np.float32(background_depth)).astype(np.float32)
            if n == 4:
                images["shadow"] = np.where(hit, np.clip(1.0 - aux[..., 1], 0.0, 1.0), 1.0).astype(np.float32)
                images["fragments"] = np.ascontiguousarray(aux[..., 2])
            if "ao" in names and self.ao_written:
                ao = _finite(readback.take(self._ao_only, full, 1, 0)[..., 0], nan=0.0, posinf=0.0, neginf=0.0)
                images["ao"] = np.where(hit, np.clip(1.0 - ao, 0.0, 1.0), 1.0).astype(np.float32)
        return images

    def release(self):
        for res in (self.fbo, self.fbo_no_depth, self._ao_fbo, self._ao_fbo_no_depth, self._ao_only,
                    self.color, self.aux, self.ao, self.depth):
            if res is not None:
                res.release()


class ColorDepthTarget:
    """RGBA32F premultiplied colour and R32F camera depth (the background depth where nothing
    drew). The volume layer and the renderer's own offscreen target are both one. ``clear``
    and ``read`` take a rect: a far object clears and reads its own few pixels."""

    def __init__(self, gpu: GpuContext, width: int, height: int):
        ctx = gpu.ctx
        self.size = (int(width), int(height))
        self.color = ctx.texture(self.size, 4, dtype="f4")
        self.depth = ctx.texture(self.size, 1, dtype="f4")
        for tex in (self.color, self.depth):
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.fbo = ctx.framebuffer(color_attachments=[self.color, self.depth])
        self._color_only = ctx.framebuffer(color_attachments=[self.color])
        self._depth_only = ctx.framebuffer(color_attachments=[self.depth])

    def _rect(self, rect: Rect) -> tuple:
        return (0, 0) + self.size if rect is None else tuple(int(v) for v in rect)

    def clear(self, background_depth: float, rect: Rect = None):
        viewport = self._rect(rect)
        self._color_only.clear(0.0, 0.0, 0.0, 0.0, viewport=viewport)
        self._depth_only.clear(float(background_depth), 0.0, 0.0, 0.0, viewport=viewport)

    def read(self, names, background_depth: float, readback: Readback, rect: Rect = None) -> dict:
        """Colour (H, W, 4) and camera depth (H, W), row 0 = top; outside ``rect`` colour 0 and
        the background depth. NaN or infinity never leaves: colour 0, depth the background."""
        w, h = self.size
        x, y, rw, rh = self._rect(rect)
        rows, cols = slice(h - y - rh, h - y), slice(x, x + rw)
        images = {}
        if {"color", "coverage"} & set(names):
            color = np.zeros((h, w, 4), np.float32)
            color[rows, cols] = _finite(readback.take(self.fbo, (x, y, rw, rh), 4, 0), nan=0.0, posinf=0.0, neginf=0.0)
            images["color"] = color
            images["coverage"] = np.ascontiguousarray(np.clip(color[..., 3], 0.0, 1.0))
        if "depth" in names:
            depth = np.full((h, w), float(background_depth), np.float32)
            depth[rows, cols] = _finite(readback.take(self.fbo, (x, y, rw, rh), 1, 1)[..., 0],
                                       nan=background_depth, posinf=background_depth, neginf=background_depth)
            images["depth"] = depth
        return images

    def release(self):
        for res in (self.fbo, self._color_only, self._depth_only, self.color, self.depth):
            res.release()


class MeshLayer(ColorDepthTarget):
    """The meshes of a headless frame: colour (opaque where a mesh is) and camera depth (the
    background depth elsewhere), which the strand passes read as the scene's depth, and a depth
    buffer of its own so the meshes hide one another."""

    def __init__(self, gpu: GpuContext, width: int, height: int):
        super().__init__(gpu, width, height)
        self.depth_buffer = gpu.ctx.depth_renderbuffer(self.size)
        self.fbo_tested = gpu.ctx.framebuffer(color_attachments=[self.color, self.depth],
                                              depth_attachment=self.depth_buffer)

    def clear(self, background_depth: float, rect: Rect = None):
        self.fbo_tested.clear(depth=1.0, viewport=self._rect(rect))   # clears the colours to 0 too
        super().clear(background_depth, rect)

    def release(self):
        self.fbo_tested.release()
        self.depth_buffer.release()
        super().release()


def checked_passepartout(value) -> tuple:
    """() or five finite floats (x0, y0, x1, y1, alpha) with alpha in [0, 1]."""
    value = tuple(float(v) for v in value)
    if value and (len(value) != 5 or not all(np.isfinite(value)) or not 0.0 <= value[4] <= 1.0):
        raise ValueError(f"a passepartout is (x0, y0, x1, y1, alpha in [0, 1]), not {value}")
    return value


def passepartout_uniforms(value: tuple) -> tuple:
    """(frame, alpha) for common/host_over.glsl's host_passepartout; alpha 0 without one."""
    return (tuple(value[:4]), value[4]) if value else ((0.0, 0.0, 0.0, 0.0), 0.0)


@dataclass
class HostTarget:
    """The host's framebuffer (Blender's viewport, from ``ctx.detect_framebuffer()``): the
    frame's hair is composited "over" its colour, premultiplied, and depth-tested against its
    depth, so the host's meshes hide the hair behind them. ``viewport``: the region drawn
    (x, y, w, h); None: the framebuffer's own viewport.

    The colour fields say what the host's image holds. ``display``: "linear" writes the
    renderer's linear colour as it is; "srgb" encodes it as a display-space image does
    (Blender's overlays, after the view transform): ``exposure`` (stops) and the sRGB OETF, then
    ``gamma``, as Blender's "Standard" view transform. ``framebuffer_srgb``: the framebuffer
    encodes writes to sRGB itself (GL_FRAMEBUFFER_SRGB on an sRGB attachment), so the display
    value is written as the linear value it encodes from. ``depth_bias``: the fraction of its
    camera depth the hair is pulled toward the camera before the depth test, so the host's own
    drawing of the same strands does not hide it."""

    framebuffer: object
    viewport: Optional[tuple] = None
    display: str = "linear"
    exposure: float = 0.0
    gamma: float = 1.0
    framebuffer_srgb: bool = False
    depth_bias: float = 0.0
    passepartout: tuple = ()

    def __post_init__(self):
        if self.display not in ("linear", "srgb"):
            raise ValueError(f"HostTarget.display must be linear or srgb, not {self.display!r}")
        self.exposure, self.gamma, self.depth_bias = float(self.exposure), float(self.gamma), float(self.depth_bias)
        if not (np.isfinite(self.exposure) and np.isfinite(self.gamma) and self.gamma > 0.0):
            raise ValueError(f"HostTarget exposure {self.exposure} and gamma {self.gamma} must be finite, gamma > 0")
        if not 0.0 <= self.depth_bias < 1.0:
            raise ValueError(f"HostTarget.depth_bias must be in [0, 1), not {self.depth_bias}")
        self.passepartout = checked_passepartout(self.passepartout)

    @property
    def encodes(self) -> bool:
        """Whether the colour needs encoding at all (else it is written as the renderer made it)."""
        return (self.display != "linear" or self.exposure != 0.0 or self.gamma != 1.0
                or bool(self.framebuffer_srgb))

    @property
    def display_uniform(self) -> tuple:
        """(2^exposure, 1 / gamma, sRGB OETF, framebuffer encodes): common/host_over.glsl's."""
        return (2.0 ** self.exposure, 1.0 / self.gamma, float(self.display == "srgb"),
                float(bool(self.framebuffer_srgb)))

    @property
    def passepartout_uniforms(self) -> tuple:
        return passepartout_uniforms(self.passepartout)

    @property
    def size(self) -> tuple:
        vp = self.viewport or self.framebuffer.viewport
        return int(vp[2]), int(vp[3])
