"""How the viewport's region sees the hair and shows its colour: the region's View and depth
bias, the scene's view transform as the overlay encodes it, a camera view's passepartout."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEPTH_BIAS = 1e-3            # hair pulled toward the camera by this fraction: Blender draws the curves too


@dataclass(frozen=True)
class Display:
    """How the viewport shows colour: the renderer's linear colour is encoded to it."""

    display: str            # "srgb" (the sRGB OETF) or "linear" (Raw, or no display device)
    exposure: float
    gamma: float
    note: str               # which view transform is approximated, for the status
    depth_bias: float = DEPTH_BIAS
    passepartout: tuple = ()  # camera view: (x0, y0, x1, y1, alpha) of the camera frame in the region

    @property
    def uniform(self) -> tuple:
        return (2.0 ** self.exposure, 1.0 / max(self.gamma, 1e-6), float(self.display == "srgb"), 0.0)

    @property
    def passepartout_uniforms(self) -> tuple:
        from ..render.targets import passepartout_uniforms
        return passepartout_uniforms(self.passepartout)


def camera_frame_rect(corners, view_matrix: np.ndarray, projection: np.ndarray, width: int, height: int) -> tuple:
    """The camera frame's corners (world) as (x0, y0, x1, y1) in the region's pixels (origin
    bottom left, as GL's); () when a corner is behind the eye (not a camera view)."""
    points = np.c_[np.asarray(corners, np.float64).reshape(-1, 3), np.ones(len(corners))]
    clip = points @ (np.asarray(projection, np.float64) @ np.asarray(view_matrix, np.float64)).T
    if not np.all(clip[:, 3] > 1e-9):
        return ()
    px = (clip[:, :2] / clip[:, 3:4] * 0.5 + 0.5) * (float(width), float(height))
    if not np.all(np.isfinite(px)):
        return ()
    return (*(float(v) for v in px.min(axis=0)), *(float(v) for v in px.max(axis=0)))


def passepartout_of(scene, rv3d, depsgraph, view_matrix, projection, width, height) -> tuple:
    """A camera view's passepartout as the overlay dims by it: the scene camera's frame in the
    region and its alpha; () outside camera view or with the passepartout off."""
    camera = scene.camera
    if rv3d.view_perspective != "CAMERA" or camera is None or camera.type != "CAMERA":
        return ()
    data = camera.data
    if not data.show_passepartout or data.passepartout_alpha <= 0.0:
        return ()
    evaluated = camera.evaluated_get(depsgraph)
    matrix = np.array(evaluated.matrix_world, np.float64)
    local = np.array([tuple(v) for v in evaluated.data.view_frame(scene=scene)], np.float64)
    world = local @ matrix[:3, :3].T + matrix[:3, 3]
    box = camera_frame_rect(world, view_matrix, projection, width, height)
    return (*box, float(data.passepartout_alpha)) if box else ()


def display_of(scene) -> Display:
    """The scene's view transform as the overlay encodes it: Standard exactly (exposure, the
    sRGB OETF, gamma); Raw or no display as linear; any other (AgX, Filmic, ...) approximated
    by Standard, and looks left out -- the status says which."""
    view, device = scene.view_settings, scene.display_settings.display_device
    transform = view.view_transform
    if device == "None" or transform == "Raw":
        return Display("linear", view.exposure, view.gamma, f"{transform}: linear, not encoded")
    note = "Standard (sRGB)" if transform == "Standard" else f"{transform} approximated by Standard (sRGB)"
    if device != "sRGB":
        note += f", the {device} display by sRGB"
    if view.look not in ("None", ""):
        note += f", look {view.look!r} left out"
    return Display("srgb", view.exposure, view.gamma, note)


def region_view(render, view_matrix: np.ndarray, projection: np.ndarray, width: int, height: int) -> tuple:
    """The region's View and the depth bias its hair gets (a fraction of the camera depth).

    An orthographic viewport's eye sits at its pivot, inside its clip range, so hair in front
    of the pivot would have a negative camera depth, which the renderer reads as no hair. The
    eye moves back behind the near plane and the projection forward by as much (every point
    keeps its window depth), and the bias becomes that fraction of the view's height: depth
    precision is even along an orthographic view."""
    if abs(projection[3, 2]) > 1e-12 or abs(projection[3, 3] - 1.0) > 1e-12 or projection[2, 2] == 0.0:
        return render.View(view_matrix, projection, width, height), DEPTH_BIAS
    near = (-1.0 - projection[2, 3]) / projection[2, 2]     # the near plane's camera-space z
    back = max(float(near), 0.0) + 1.0
    behind, ahead = np.eye(4), np.eye(4)
    behind[2, 3], ahead[2, 3] = -back, back
    view = render.View(behind @ view_matrix, projection @ ahead, width, height)
    return view, DEPTH_BIAS * 2.0 / abs(float(projection[1, 1])) / back
