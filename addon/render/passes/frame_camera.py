"""The frame's camera block (common/frame_camera.glsl, CAMERA_BLOCK): its values from a view,
written once a frame by the renderer (uploaded only when the bytes changed) and bound on
UBO["CAMERA"] by every program drawn from the frame's view."""
from __future__ import annotations

import numpy as np

from .base import mat4_bytes


def near_distance(projection, orthographic: bool) -> float:
    """The near plane's distance along the view axis from a GL projection (0 when it lies at or
    behind the camera plane, or the matrix does not say)."""
    p = np.asarray(projection, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        near = (p[2, 3] + 1.0) / p[2, 2] if orthographic else p[2, 3] / (p[2, 2] - 1.0)
    return float(near) if np.isfinite(near) and near > 0.0 else 0.0


def camera_values(view) -> dict:
    """CAMERA_BLOCK's members for ``view`` (a render.view.View)."""
    return {
        "hp_view": mat4_bytes(view.view_matrix),
        "hp_projection": mat4_bytes(view.projection),
        "hp_eye": tuple(float(x) for x in view.camera_position),
        "hp_orthographic": 1 if view.is_orthographic else 0,
        "hp_eye_forward": tuple(float(x) for x in view.forward),
        "hp_near": near_distance(view.projection, view.is_orthographic),
        "hp_viewport": (float(view.width), float(view.height)),
    }


def bind_camera(frame, program) -> None:
    """The frame's camera block (written by the renderer for the frame's view) for ``program``."""
    frame.camera_block.bind(program)
