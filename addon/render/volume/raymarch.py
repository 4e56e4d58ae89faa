"""Volume raymarch pass (the far LoD): bounding-box proxy, constant-step march to the density
isosurface with optional min/max-mip empty-space skipping, Kajiya-Kay with voxel tangents,
density self-shadowing toward each light and local ambient occlusion.

Target layout for :meth:`RaymarchPass.run`: a framebuffer whose colour attachment 0 takes
premultiplied RGBA (rgba32f/rgba16f) and attachment 1 (optional) the camera depth (r32f,
distance along the view axis, like Blender's Z); gl_FragDepth is written too, so a depth
attachment composes the volume with other geometry. Pixels without hair are left untouched
(the caller clears: colour 0, camera depth 1e10).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional, Sequence

import moderngl
import numpy as np

from ...strands import StrandSet
from ..passes.base import mat4_bytes
from ..lights import Light
from ..lights import light_uniforms as shared_light_uniforms
from . import shaders
from .grid import VolumeError, VoxelGrid

MAX_LIGHTS = 4
MAX_MIP_LEVELS = 12
DENSITY_UNIT, TANGENT_UNIT = 0, 1
MIP_BINDING = 8
MIN_SHADOW_STEP_VOXELS = 0.1


@dataclass
class VolumeSettings:
    """Knobs of the volume raymarch. Densities are in strand counts per voxel (after the
    filter); optical depth is the sum of density x step length in voxels."""

    step_voxels: float = 0.5               # view ray step
    density_threshold: float = 0.5         # isosurface level
    empty_space_skipping: bool = True      # min/max mip hierarchy (needs grid.mip_buffer)
    diffuse: float = 0.75                  # Kajiya-Kay diffuse weight
    primary: tuple = (0.08, 120.0, 0.30)   # highlight in the light's colour: shift, exponent, strength
    secondary: tuple = (0.10, 24.0, 0.40)  # highlight in the hair colour: shift, exponent, strength
    ambient: tuple = (0.06, 0.06, 0.07)
    shadows: bool = True
    shadow_opacity: float = 0.2            # one strand's opacity for the light (as Settings)
    strand_spacing: float = 2e-3           # strands along a light ray, per metre past the first (as Settings)
    shadow_epsilon: float = 5e-4           # depth past the first strand that counts as behind it (m)
    shadow_step_voxels: float = 1.0
    ambient_occlusion: bool = True
    ao_radius_voxels: float = 1.5
    ao_strength: float = 0.5               # AO = exp(-strength x strand layers around the point)
    strand_layers: float = 0.0             # optical depth one count adds per voxel (coverage.py);
                                           # > 0 blends the visible layer, 0: opaque isosurface
    background_depth: float = 1e10
    timing: bool = True

    def __post_init__(self):
        for name in ("step_voxels", "density_threshold", "diffuse",
                     "shadow_opacity", "strand_spacing", "shadow_epsilon", "shadow_step_voxels", "ao_radius_voxels", "ao_strength", "strand_layers",
                     "background_depth"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise VolumeError(f"VolumeSettings.{name} must be finite, got {value}")
            setattr(self, name, value)
        if self.step_voxels <= 0.0 or self.shadow_step_voxels <= 0.0:
            raise VolumeError("VolumeSettings step sizes must be > 0")
        if self.strand_spacing <= 0.0:
            raise VolumeError("VolumeSettings.strand_spacing must be > 0")
        self.step_voxels = max(self.step_voxels, 0.05)
        self.shadow_step_voxels = max(self.shadow_step_voxels, MIN_SHADOW_STEP_VOXELS)
        self.ambient = tuple(float(c) for c in np.asarray(self.ambient, np.float64).reshape(3))
        for name in ("primary", "secondary"):
            lobe = tuple(float(c) for c in np.asarray(getattr(self, name), np.float64).reshape(3))
            if not all(math.isfinite(c) for c in lobe):
                raise VolumeError(f"VolumeSettings.{name} must be finite, got {lobe}")
            setattr(self, name, lobe)

    def replace(self, **changes) -> "VolumeSettings":
        return replace(self, **changes)


def as_light(light) -> Light:
    if isinstance(light, Light):
        return light
    if isinstance(light, dict):
        return Light(**light)
    raise VolumeError(f"expected a Light or a dict of Light fields, got {type(light).__name__}")


def light_uniforms(lights: Sequence) -> dict:
    return shared_light_uniforms([as_light(l) for l in lights], MAX_LIGHTS)


def camera_inside_box(view_matrix, projection, lo, hi) -> bool:
    """True when the eye is in the box or the near-plane rectangle cuts it: then the proxy's
    front faces may be clipped away, and back faces are drawn instead (the fragment shader
    starts every ray at the eye either way). Separating-axis test of the quad and the box."""
    inv = np.linalg.inv(np.asarray(projection, np.float64) @ np.asarray(view_matrix, np.float64))
    quad = []
    for x, y in ((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)):
        c = inv @ np.array([x, y, -1.0, 1.0])
        quad.append(c[:3] / c[3])
    quad = np.array(quad)
    lo = np.asarray(lo, np.float64)
    hi = np.asarray(hi, np.float64)
    eye = np.linalg.inv(np.asarray(view_matrix, np.float64))[:3, 3]
    if np.all((eye >= lo) & (eye <= hi)):
        return True
    center, half = (lo + hi) / 2.0, (hi - lo) / 2.0
    edges = [quad[(i + 1) % 4] - quad[i] for i in range(4)]
    axes = list(np.eye(3)) + [np.cross(edges[0], edges[1])]
    axes += [np.cross(e, a) for e in edges[:2] for a in np.eye(3)]
    for axis in axes:
        length = np.linalg.norm(axis)
        if length < 1e-12:
            continue
        axis = axis / length
        proj = (quad - center) @ axis
        radius = float(np.abs(axis) @ half)
        if proj.min() > radius * 1.001 + 1e-9 or proj.max() < -radius * 1.001 - 1e-9:
            return False
    return True


class RaymarchPass:
    """Owns the raymarch program and proxy; ``run`` draws one grid into a framebuffer."""

    name = "volume_raymarch"

    def __init__(self, gpu=None, version: Optional[int] = None):
        self.gpu = shaders.as_gpu_context(gpu)
        self.version = int(version or (430 if self.gpu.tier.storage_buffers else 330))
        self.program = shaders.render(self.gpu, "volume/raymarch.vert", "volume/raymarch.frag",
                                      version=self.version)
        self.vao = self.gpu.ctx.vertex_array(self.program, [])

    def run(self, grid: VoxelGrid, view_matrix, projection, width: int, height: int, lights=(),
            hair_color=(0.30, 0.16, 0.07), framebuffer=None,
            settings: Optional[VolumeSettings] = None) -> dict:
        """Draw ``grid`` seen by the camera into ``framebuffer`` (default: the bound one).
        Returns a report: GPU ms, whether mips and back faces were used, lights ignored."""
        s = settings or VolumeSettings()
        if grid.filtered_texture is None:
            raise VolumeError("the grid has no GPU textures: upload a CPU grid first (upload_grid)")
        ctx = self.gpu.ctx
        width, height = int(width), int(height)
        view = np.asarray(view_matrix, np.float64).reshape(4, 4)
        proj = np.asarray(projection, np.float64).reshape(4, 4)
        if not (np.isfinite(view).all() and np.isfinite(proj).all()):
            raise VolumeError("view and projection matrices must be finite")
        cam = np.linalg.inv(view)
        ortho = abs(proj[3, 2]) < 1e-12 and abs(proj[3, 3] - 1.0) < 1e-12
        lo, hi = grid.bounds
        inside = camera_inside_box(view, proj, lo, hi)
        use_mip = bool(s.empty_space_skipping and grid.mip_buffer is not None
                       and self.version >= 430 and grid.mip_levels)
        levels = grid.mip_levels if use_mip else []
        if len(levels) > MAX_MIP_LEVELS:
            raise VolumeError(f"{len(levels)} mip levels exceed {MAX_MIP_LEVELS}")
        n = grid.resolution
        offsets = np.zeros(MAX_MIP_LEVELS, np.int32)
        sizes = np.ones(MAX_MIP_LEVELS, np.int32)
        for i, level in enumerate(levels):
            offsets[i], sizes[i] = level.offset, level.size
        # The light march steps at most one strand spacing: a coarse voxel spans several, and
        # the deep shadow counts strands per spacing (coarser steps band the shadow).
        spacing_voxels = s.strand_spacing / float(np.max(grid.voxel_size))
        shadow_step = min(max(spacing_voxels, MIN_SHADOW_STEP_VOXELS), s.shadow_step_voxels)
        brute = int(math.ceil(math.sqrt(3.0) * n / min(s.step_voxels, shadow_step))) + 8
        forward = -cam[:3, 2] / max(np.linalg.norm(cam[:3, 2]), 1e-30)
        lights = list(lights or [])
        values = {
            "hp_view": mat4_bytes(view), "hp_projection": mat4_bytes(proj),
            "hp_box_lo": tuple(map(float, lo)), "hp_box_hi": tuple(map(float, hi)),
            "hp_eye": tuple(map(float, cam[:3, 3])), "hp_eye_forward": tuple(map(float, forward)),
            "hp_orthographic": 1 if ortho else 0, "hp_viewport": (float(width), float(height)),
            "hp_grid_origin": tuple(map(float, grid.origin)),
            "hp_grid_inv_voxel": tuple(float(np.float32(1.0) / np.float32(v)) for v in grid.voxel_size),
            "hp_grid_n": n,
            "hp_density": DENSITY_UNIT, "hp_tangent": TANGENT_UNIT,
            "hp_use_mip": 1 if use_mip else 0, "hp_mip_levels": len(levels),
            "hp_mip_offset": offsets.tobytes(), "hp_mip_size": sizes.tobytes(),
            "hp_max_steps": brute * (len(levels) + 2),
            "hp_step_voxels": s.step_voxels, "hp_threshold": s.density_threshold,
            "hp_hair_color": tuple(float(c) for c in np.asarray(hair_color, np.float64).reshape(3)),
            "hp_ambient": s.ambient, "hp_kk_diffuse": s.diffuse,
            "hp_kk_primary": s.primary, "hp_kk_secondary": s.secondary,
            "hp_shadows": 1 if s.shadows else 0,
            "hp_shadow_opacity": min(max(s.shadow_opacity, 0.0), 1.0),
            "hp_inv_strand_spacing": 1.0 / s.strand_spacing,
            "hp_shadow_epsilon": max(s.shadow_epsilon, 0.0),
            "hp_shadow_step_voxels": shadow_step,
            "hp_ao": 1 if s.ambient_occlusion else 0, "hp_ao_radius": s.ao_radius_voxels,
            "hp_ao_strength": s.ao_strength, "hp_strand_layers": max(s.strand_layers, 0.0),
            **light_uniforms(lights),
        }
        shaders.set_uniforms(self.program, values)
        grid.filtered_texture.use(DENSITY_UNIT)
        if grid.tangent_texture is not None:
            grid.tangent_texture.use(TANGENT_UNIT)
        else:
            _zero_tangent(self.gpu).use(TANGENT_UNIT)
        if use_mip:
            grid.mip_buffer.bind_to_storage_buffer(MIP_BINDING)

        if framebuffer is not None:
            framebuffer.use()
        ctx.viewport = (0, 0, width, height)
        ctx.enable(moderngl.CULL_FACE | moderngl.DEPTH_TEST)
        ctx.disable(moderngl.BLEND)
        ctx.depth_func = "<="
        ctx.cull_face = "front" if inside else "back"
        timer = shaders.GpuTimer(ctx, s.timing, shaders.is_software_renderer(ctx) and s.timing)
        with timer.measure("raymarch"):
            self.vao.render(moderngl.TRIANGLES, vertices=36)
        ctx.cull_face = "back"
        ctx.disable(moderngl.CULL_FACE)
        gpu_ms = timer.results()
        return {"gpu_ms": gpu_ms, "wall_ms": timer.wall_results(), "empty_space_skipping": use_mip,
                "mip_levels": len(levels), "camera_inside": inside,
                "faces": "back" if inside else "front",
                "lights_ignored": max(len(lights) - MAX_LIGHTS, 0)}

    def release(self):
        self.vao.release()


def _zero_tangent(gpu):
    tex = gpu.cache.get("volume_zero_tangent")
    if tex is None:
        tex = gpu.ctx.texture3d((1, 1, 1), 4, np.zeros(4, np.float16).tobytes(), dtype="f2")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        gpu.cache["volume_zero_tangent"] = tex
    return tex


def screen_rect(view_matrix, projection, lo, hi, width: int, height: int) -> Optional[tuple]:
    """The pixels the grid box can cover, (x, y, w, h) with y up from the bottom row as GL
    counts it, one pixel of margin; None (the whole target) when a corner is at or behind the
    eye plane, where a projected corner says nothing. The proxy draws nothing outside it, so a
    far object clears and reads back its own few pixels, not the whole frame."""
    mvp = np.asarray(projection, np.float64).reshape(4, 4) @ np.asarray(view_matrix, np.float64).reshape(4, 4)
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    clip = corners @ mvp.T
    if not (np.isfinite(clip).all() and (clip[:, 3] > 1e-9).all()):
        return None
    ndc = clip[:, :2] / clip[:, 3:4]
    size = np.array([width, height], np.float64)
    px_lo = np.clip(np.floor((ndc.min(axis=0) * 0.5 + 0.5) * size) - 1, 0, size)
    px_hi = np.clip(np.ceil((ndc.max(axis=0) * 0.5 + 0.5) * size) + 1, 0, size)
    x0, y0 = int(px_lo[0]), int(px_lo[1])
    return x0, y0, max(int(px_hi[0]) - x0, 0), max(int(px_hi[1]) - y0, 0)


class VolumeTarget:
    """Offscreen target for the volume: rgba32f colour, r32f camera depth, depth buffer.
    ``clear`` and ``read`` take the screen rect the grid can cover (None: all of it)."""

    def __init__(self, gpu, width: int, height: int):
        ctx = gpu.ctx
        self.size = (int(width), int(height))
        self.color = ctx.texture(self.size, 4, dtype="f4")
        self.depth = ctx.texture(self.size, 1, dtype="f4")
        self.depth_buffer = ctx.depth_renderbuffer(self.size)
        self.fbo = ctx.framebuffer(color_attachments=[self.color, self.depth],
                                   depth_attachment=self.depth_buffer)
        self._depth_only = ctx.framebuffer(color_attachments=[self.depth])

    def _rect(self, rect) -> tuple:
        return (0, 0) + self.size if rect is None else tuple(int(v) for v in rect)

    def clear(self, background_depth: float = 1e10, rect: Optional[tuple] = None):
        viewport = self._rect(rect)
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0, viewport=viewport)
        self._depth_only.clear(float(background_depth), 0.0, 0.0, 0.0, viewport=viewport)

    def read(self, background_depth: float = 1e10, rect: Optional[tuple] = None) -> tuple:
        """(colour (H, W, 4), camera depth (H, W)), row 0 = top; outside ``rect`` colour 0 and
        the background depth. NaN or infinity never leaves: colour 0, depth the background."""
        w, h = self.size
        color = np.zeros((h, w, 4), np.float32)
        depth = np.full((h, w), float(background_depth), np.float32)
        x, y, rw, rh = self._rect(rect)
        if rw > 0 and rh > 0:
            rows, cols = slice(h - y - rh, h - y), slice(x, x + rw)
            c = np.frombuffer(self.fbo.read(viewport=(x, y, rw, rh), components=4, attachment=0,
                                            dtype="f4"), np.float32).reshape(rh, rw, 4)[::-1]
            d = np.frombuffer(self.fbo.read(viewport=(x, y, rw, rh), components=1, attachment=1,
                                            dtype="f4"), np.float32).reshape(rh, rw)[::-1]
            color[rows, cols] = np.nan_to_num(c, nan=0.0, posinf=0.0, neginf=0.0)
            depth[rows, cols] = np.nan_to_num(d, nan=background_depth, posinf=background_depth,
                                              neginf=background_depth)
        return color, depth

    def release(self):
        for res in (self.fbo, self._depth_only, self.color, self.depth, self.depth_buffer):
            res.release()


def volume_target(gpu, width: int, height: int) -> VolumeTarget:
    """The context's VolumeTarget of this size, kept between frames (a new size replaces it)."""
    target = gpu.cache.get("volume_target")
    if target is None or target.size != (int(width), int(height)):
        if target is not None:
            target.release()
        target = VolumeTarget(gpu, width, height)
        gpu.cache["volume_target"] = target
    return target


def raymarch_pass(gpu) -> RaymarchPass:
    gpu = shaders.as_gpu_context(gpu)
    rp = gpu.cache.get("volume_raymarch_pass")
    if rp is None:
        rp = RaymarchPass(gpu)
        gpu.cache["volume_raymarch_pass"] = rp
    return rp


def render_volume(ctx, strands: Optional[StrandSet], view_matrix, projection, width: int, height: int,
                  lights=(), hair_color=None, resolution: int = 128, method: str = "segment",
                  filter: Optional[str] = None, settings: Optional[VolumeSettings] = None,
                  grid: Optional[VoxelGrid] = None) -> dict:
    """Voxelize (unless ``grid`` is given) and raymarch into an offscreen target.

    Returns dict(color (H, W, 4) float32 premultiplied, row 0 = top; depth (H, W) float32 camera
    depth, background 1e10; report: voxelize and raymarch timings, flags; grid)."""
    from .voxelize import voxelize

    gpu = shaders.as_gpu_context(ctx)
    s = settings or VolumeSettings()
    report: dict = {}
    if grid is None:
        if strands is None:
            raise VolumeError("render_volume needs strands or a grid")
        grid = voxelize(strands, resolution, method, filter, ctx=gpu, mip=s.empty_space_skipping)
        report["voxelize_gpu_ms"] = dict(grid.timings_ms)
        report["voxelize_wall_ms"] = dict(grid.wall_ms)
    if hair_color is None:
        hair_color = (0.30, 0.16, 0.07)
        if strands is not None and strands.color is not None and strands.point_count:
            hair_color = tuple(float(c) for c in strands.color.mean(axis=0))
    target = volume_target(gpu, width, height)
    rect = screen_rect(view_matrix, projection, *grid.bounds, width, height)
    target.clear(s.background_depth, rect)
    report.update(raymarch_pass(gpu).run(grid, view_matrix, projection, width, height, lights,
                                         hair_color, target.fbo, s))
    color, depth = target.read(s.background_depth, rect)
    return {"color": color, "depth": depth, "report": report, "grid": grid}
