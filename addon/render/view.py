"""The camera of a frame: world->camera matrix (OpenGL convention) and projection.

Matrices are numpy (4, 4), column-vector convention: ``p_camera = view_matrix @ p_world``.
The camera looks down its -Z axis; +Y is up in the image.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..strands import HairError


class ViewError(HairError):
    """A camera that cannot be drawn from (empty size, bad matrices or lens)."""


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-12:
        raise ViewError(f"direction {v.tolist()} has no length")
    return v / n


def look_at_matrix(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """World->camera matrix of a camera at ``eye`` looking at ``target``."""
    eye = np.asarray(eye, dtype=np.float64).reshape(3)
    forward = _unit(np.asarray(target, dtype=np.float64) - eye)
    up = _unit(up)
    if abs(float(forward @ up)) > 0.999:  # looking along up: pick another up
        up = np.array([0.0, 1.0, 0.0]) if abs(forward[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    right = _unit(np.cross(forward, up))
    true_up = np.cross(right, forward)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = right, true_up, -forward
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective_matrix(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    if not (0.0 < fov_y_deg < 180.0) or near <= 0.0 or far <= near or aspect <= 0.0:
        raise ViewError(f"bad perspective: fov {fov_y_deg}, aspect {aspect}, near {near}, far {far}")
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic_matrix(half_width: float, half_height: float, near: float, far: float) -> np.ndarray:
    if half_width <= 0 or half_height <= 0 or far <= near:
        raise ViewError(f"bad orthographic: {half_width}x{half_height}, near {near}, far {far}")
    m = np.eye(4)
    m[0, 0], m[1, 1] = 1.0 / half_width, 1.0 / half_height
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


@dataclass
class View:
    """view_matrix: world->camera; projection: camera->clip; image size in pixels."""

    view_matrix: np.ndarray
    projection: np.ndarray
    width: int
    height: int

    def __post_init__(self):
        self.view_matrix = np.asarray(self.view_matrix, dtype=np.float64).reshape(4, 4)
        self.projection = np.asarray(self.projection, dtype=np.float64).reshape(4, 4)
        self.width, self.height = int(self.width), int(self.height)
        if self.width < 1 or self.height < 1:
            raise ViewError(f"view size {self.width}x{self.height} is empty")
        if not (np.isfinite(self.view_matrix).all() and np.isfinite(self.projection).all()):
            raise ViewError("view matrices must be finite")

    @property
    def camera_to_world(self) -> np.ndarray:
        return np.linalg.inv(self.view_matrix)

    @property
    def camera_position(self) -> np.ndarray:
        return self.camera_to_world[:3, 3].copy()

    @property
    def forward(self) -> np.ndarray:
        """World direction the camera looks along (its -Z axis)."""
        return _unit(-self.camera_to_world[:3, 2])

    @property
    def is_orthographic(self) -> bool:
        return abs(self.projection[3, 2]) < 1e-12 and abs(self.projection[3, 3] - 1.0) < 1e-12

    @property
    def view_projection(self) -> np.ndarray:
        return self.projection @ self.view_matrix

    @classmethod
    def look_at(cls, eye, target, up=(0.0, 0.0, 1.0), fov_y_deg: float = 40.0,
                width: int = 256, height: int = 256, near: float = 0.01, far: float = 100.0) -> "View":
        return cls(look_at_matrix(eye, target, up),
                   perspective_matrix(fov_y_deg, width / height, near, far), width, height)

    @classmethod
    def frame_bbox(cls, lo, hi, width: int = 256, height: int = 256, direction=(0.0, 1.0, 0.0),
                   up=(0.0, 0.0, 1.0), fov_y_deg: float = 40.0, margin: float = 1.1) -> "View":
        """A perspective camera that fits the bbox's bounding sphere, looking along ``direction``
        (default +Y: Blender's front view of a Z-up scene)."""
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        center = (lo + hi) / 2.0
        radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-6) * margin
        half_fov_y = math.radians(fov_y_deg) / 2.0
        half_fov_x = math.atan(math.tan(half_fov_y) * width / height)
        distance = radius / math.sin(min(half_fov_y, half_fov_x))
        eye = center - _unit(direction) * distance
        near = max(distance - radius * 1.5, distance * 1e-3)
        far = distance + radius * 1.5
        return cls.look_at(eye, center, up, fov_y_deg, width, height, near, far)
