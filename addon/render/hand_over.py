"""The viewport's offscreen hand-over (Vulkan, Metal): what a frame sends back to Blender's
thread, made lean. A whole frame read back as RGBA32F colour and R32F depth was 20 bytes a
pixel (20.6 MB at 1311×786) and went up again as ``gpu`` textures; this reads only the hair's
screen rectangle, colour as half floats (GL converts on the read: 8 bytes a pixel, a relative
error of 2^-11, below one 8-bit display step) and the depth beside it, 12 bytes a pixel of
the rectangle.

The rectangle is the raster objects' bounding boxes projected, grown by their widest strand,
a quarter of their longest segment (a Catmull-Rom piece may leave its control polygon's
box: curve_pieces.glsl) and the coverage pad, so it holds every pixel the frame drew. Frames
with a volume, with meshes in the image or with their shadow factors asked for are read whole
(their colour still as half floats): the rectangle would not bound them."""
from __future__ import annotations

import math

import numpy as np

from .curve_subdivision import longest_segment
from .targets import _finite

PAD_PX = 2.0    # beyond the widest strand's half width and the coverage pad


def _widest(fo) -> float:
    strands = fo.strands
    return float(strands.thickness.max()) if strands.thickness is not None else float(fo.look.strand_diameter)


def _grown_corners(fo) -> np.ndarray:
    """The 8 corners of the object's bounding box grown by what may lie beyond its points."""
    lo, hi = (np.asarray(b, np.float64) for b in fo.bbox)
    widest = fo.state.memo("widest", (fo.token,), lambda: _widest(fo)) * max(fo.lod.thinning.uniform()[2], 1.0)
    longest = fo.state.memo("longest", (fo.token,), lambda: longest_segment(fo.strands))
    grow = widest + (0.25 * math.sqrt(3.0) * longest if fo.subdivisions > 1 else 0.0)
    lo, hi = lo - grow, hi + grow
    return np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def hair_rect(plan) -> tuple:
    """(x, y, w, h) with y up, as GL reads: the pixels the raster objects can cover (the whole
    frame where one reaches behind the camera)."""
    view = plan.view
    size = (view.width, view.height)
    if not plan.raster:
        return (0, 0, 0, 0)
    clip = np.concatenate([_grown_corners(fo) for fo in plan.raster]) @ view.view_projection.T
    if not (clip[:, 3] > 1e-9).all():
        return (0, 0, *size)
    ndc = clip[:, :2] / clip[:, 3:4]
    pad = PAD_PX + 0.5 * max(fo.look.min_width_px for fo in plan.raster) + plan.settings.aa_pad_px
    lo = np.floor((ndc.min(axis=0) + 1.0) * 0.5 * size - pad)
    hi = np.ceil((ndc.max(axis=0) + 1.0) * 0.5 * size + pad)
    x0, y0 = (int(max(v, 0)) for v in lo)
    x1, y1 = int(min(hi[0], size[0])), int(min(hi[1], size[1]))
    return (x0, y0, max(x1 - x0, 0), max(y1 - y0, 0))


def leanly_read(frame, read: tuple, readback) -> dict | None:
    """{"color": half floats (h, w, 4), "depth": (h, w), "rect": (x, top row, w, h)} of the
    hair's rectangle, or None where the frame must be read whole (see the module docstring)."""
    plan = frame.plan
    whole = plan.volume or frame.raster_layer is None or frame.mesh_layer is not None \
        or set(read) - {"color", "depth"}
    if whole:
        return None
    layer = frame.raster_layer
    x, y, w, h = hair_rect(plan)
    color = _finite(readback.take(layer.fbo, (x, y, w, h), 4, 0, "f2"), nan=0.0, posinf=65000.0, neginf=0.0)
    aux = readback.take(layer.fbo, (x, y, w, h), layer.aux_components, 1)
    aux = _finite(aux, nan=0.0, posinf=0.0, neginf=0.0)
    hit = aux[..., 3] > 0.5 if layer.aux_components == 4 else aux[..., 0] > 0.0
    depth = np.where(hit, aux[..., 0], np.float32(plan.settings.background_depth)).astype(np.float32)
    return {"color": color, "depth": depth, "rect": (x, plan.view.height - y - h, w, h)}
