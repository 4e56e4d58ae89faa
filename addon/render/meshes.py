"""The scene's meshes as a frame draws them beside the hair: a triangle soup in world space
(three corners per triangle, each with its normal and linear base colour), so a flat face, a
smooth one and a per-material colour all need nothing but corners. Headless frames draw them
(depth, simple shading, shadows both ways); a host frame (Blender's viewport, which draws its
own meshes) takes them only to darken them with the hair's shadow.

No bpy here: blender/mesh_io.py reads Blender's evaluated meshes into SceneMeshes.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from ..strands import HairError

DEFAULT_MESH_COLOR = (0.8, 0.8, 0.8)   # linear RGB of a mesh without a material (Blender's default grey)


class MeshError(HairError):
    """A mesh a frame cannot draw: says which and what."""


@dataclass(frozen=True)
class SceneMesh:
    """One mesh object of a frame under a stable ``key`` (its name in the report).

    positions, normals, colors: (3 T, 3) float32, corner after corner of T triangles. A
    ``version`` lets the renderer keep the GPU copy while it is unchanged (None: sent every
    frame)."""

    key: str
    positions: np.ndarray
    normals: np.ndarray
    colors: np.ndarray
    version: Optional[int] = None

    def __post_init__(self):
        n = None
        for name in ("positions", "normals", "colors"):
            array = np.ascontiguousarray(getattr(self, name), dtype=np.float32)
            if array.ndim != 2 or array.shape[1] != 3 or array.shape[0] % 3:
                raise MeshError(f"mesh {self.key!r}: {name} must be (3 x triangles, 3), got {array.shape}")
            if n is not None and len(array) != n:
                raise MeshError(f"mesh {self.key!r}: {name} has {len(array)} corners, positions {n}")
            n = len(array)
            object.__setattr__(self, name, array)
        bad = ~np.isfinite(self.positions).all(axis=1)
        if bad.any():
            raise MeshError(f"mesh {self.key!r}: corner {int(np.flatnonzero(bad)[0])} is not finite "
                            f"({int(bad.sum())} bad corner(s) in all)")
        # Normals and colours only shade: a bad one is made harmless, never a NaN pixel.
        np.nan_to_num(self.normals, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        np.nan_to_num(self.colors, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        np.clip(self.colors, 0.0, None, out=self.colors)

    @property
    def triangle_count(self) -> int:
        return len(self.positions) // 3

    def bbox(self) -> tuple:
        if not len(self.positions):
            return np.zeros(3), np.zeros(3)
        return self.positions.min(axis=0).astype(np.float64), self.positions.max(axis=0).astype(np.float64)

    def interleaved(self) -> np.ndarray:
        """(3 T, 9) float32 rows of position, normal, colour: the vertex buffer's bytes."""
        return np.ascontiguousarray(np.hstack([self.positions, self.normals, self.colors]))


def triangle_soup(key: str, vertices: np.ndarray, corners: np.ndarray, normals: np.ndarray,
                  colors: np.ndarray, version: Optional[int] = None) -> SceneMesh:
    """A SceneMesh from indexed data: ``vertices`` (V, 3), ``corners`` (3 T,) vertex index of
    each triangle corner, ``normals`` and ``colors`` per corner (3 T, 3). Indices out of range
    are an error naming the mesh, never a read past the array."""
    vertices = np.asarray(vertices, np.float32).reshape(-1, 3)
    corners = np.asarray(corners, np.int64).reshape(-1)
    if len(corners) and (corners.min() < 0 or corners.max() >= len(vertices)):
        raise MeshError(f"mesh {key!r}: a triangle corner names vertex {int(corners.max())} "
                        f"of {len(vertices)}")
    return SceneMesh(key, vertices[corners], normals, colors, version)


def meshes_bbox(meshes) -> Optional[tuple]:
    """(lo, hi) over every mesh with triangles, or None."""
    boxes = [m.bbox() for m in meshes if m.triangle_count]
    if not boxes:
        return None
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


def sphere_mesh(key: str, center, radius: float, color=DEFAULT_MESH_COLOR, segments: int = 32,
                rings: int = 16, version: Optional[int] = None) -> SceneMesh:
    """A UV sphere with smooth normals: a stand-in head for tests, benchmarks and demos."""
    theta = np.linspace(0.0, np.pi, rings + 1)
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    normals = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    a = (i * (segments + 1) + j).ravel()
    b, c, d = a + segments + 1, a + 1, a + segments + 2
    corners = np.stack([a, b, c, c, b, d], axis=1).reshape(-1)
    vertices = np.asarray(center, np.float64) + float(radius) * normals
    colors = np.broadcast_to(np.asarray(color, np.float32), (len(corners), 3))
    return triangle_soup(key, vertices, corners, normals[corners], colors, version)
