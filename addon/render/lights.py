"""Lights of a frame and the light-space camera of each one's deep shadow map.

Intensity is a plain multiplier of the light colour (preview lighting: no distance
falloff). Directions point from the light toward the scene.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..strands import HairError
from .shader_interface import LIGHT_KINDS  # kind -> the code the shaders read (HP_LIGHT_<KIND>)
from .view import look_at_matrix, orthographic_matrix, perspective_matrix, _unit


class LightError(HairError):
    """A light with an unknown kind or non-finite parameters."""



@dataclass
class Light:
    """kind 'sun' | 'point' | 'spot'. spot_angle is the full cone angle in radians (Blender's
    spot_size); spot_blend the soft fraction of the cone edge (Blender's spot_blend)."""

    kind: str = "sun"
    color: tuple = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    direction: tuple = (0.0, 0.0, -1.0)
    position: tuple = (0.0, 0.0, 1.0)
    spot_angle: float = math.radians(45.0)
    spot_blend: float = 0.15
    cast_shadow: bool = True

    def __post_init__(self):
        if self.kind not in LIGHT_KINDS:
            raise LightError(f"light kind {self.kind!r}: use one of {sorted(LIGHT_KINDS)}")
        self.color = tuple(float(c) for c in np.asarray(self.color, dtype=np.float64).reshape(3))
        self.direction = tuple(_unit(self.direction))
        self.position = tuple(float(c) for c in np.asarray(self.position, dtype=np.float64).reshape(3))
        self.spot_angle = float(min(max(self.spot_angle, 1e-3), math.radians(179.0)))
        for value in (*self.color, self.intensity, *self.position):
            if not math.isfinite(value):
                raise LightError("light parameters must be finite")

    @classmethod
    def sun(cls, direction, color=(1.0, 1.0, 1.0), intensity=1.0, **kw) -> "Light":
        return cls("sun", color, intensity, direction=direction, **kw)

    @classmethod
    def point(cls, position, color=(1.0, 1.0, 1.0), intensity=1.0, **kw) -> "Light":
        return cls("point", color, intensity, position=position, **kw)

    @classmethod
    def spot(cls, position, direction, spot_angle=math.radians(45.0), color=(1.0, 1.0, 1.0),
             intensity=1.0, **kw) -> "Light":
        return cls("spot", color, intensity, direction=direction, position=position,
                   spot_angle=spot_angle, **kw)

    @property
    def radiance(self) -> np.ndarray:
        return np.asarray(self.color) * max(float(self.intensity), 0.0)


@dataclass
class LightCamera:
    """World->light-camera and projection of one shadow map; depth is linear along -Z."""

    view_matrix: np.ndarray
    projection: np.ndarray
    note: str = ""

    @property
    def view_projection(self) -> np.ndarray:
        return self.projection @ self.view_matrix


POINT_LIGHT_INSIDE_FOV_DEG = 120.0


def light_camera(light: Light, lo, hi) -> LightCamera:
    """The light-space camera whose depth map covers the hair bbox.

    sun: orthographic, square, fitted to the bbox's bounding sphere, looking along the
         light direction.
    spot: perspective from the light position along its direction, field of view = cone.
    point: a single perspective toward the bbox centre wide enough for its bounding sphere
         (no cube map); a light inside that sphere gets a 120 degree view toward the centre
         and hair outside that frustum is left unshadowed.
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    center = (lo + hi) / 2.0
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-4) * 1.02
    if light.kind == "sun":
        d = np.asarray(light.direction)
        eye = center - d * (2.0 * radius)
        return LightCamera(look_at_matrix(eye, center, _up_for(d)),
                           orthographic_matrix(radius, radius, 0.5 * radius, 3.5 * radius),
                           "orthographic fit to the hair bounds")
    pos = np.asarray(light.position)
    to_center = center - pos
    dist = float(np.linalg.norm(to_center))
    far = dist + radius * 1.05
    near = max(dist - radius * 1.05, far * 1e-3)
    if light.kind == "spot":
        d = np.asarray(light.direction)
        fov = math.degrees(light.spot_angle)
        return LightCamera(look_at_matrix(pos, pos + d, _up_for(d)),
                           perspective_matrix(min(fov, 170.0), 1.0, near, far),
                           f"perspective along the spot, {fov:.0f} degree cone")
    if dist < 1e-6:
        to_center = np.array([0.0, 0.0, -1.0])
        dist = 1.0
    d = to_center / dist
    if dist > radius:
        fov = math.degrees(2.0 * math.asin(min(radius / dist, 1.0))) * 1.02
        note = "perspective toward the hair centre covering its bounds"
    else:
        fov = POINT_LIGHT_INSIDE_FOV_DEG
        note = "light inside the hair bounds: 120 degree view toward the centre, rest unshadowed"
    return LightCamera(look_at_matrix(pos, pos + d, _up_for(d)),
                       perspective_matrix(min(fov, 170.0), 1.0, near, far), note)


def _up_for(direction) -> tuple:
    return (0.0, 1.0, 0.0) if abs(float(np.asarray(direction)[2])) > 0.9 else (0.0, 0.0, 1.0)


def vec4_array(rows, count: int) -> bytes:
    """Rows of 4 floats padded with zeros to ``count`` rows: a GLSL vec4[count] uniform."""
    out = np.zeros((count, 4), np.float32)
    for i, row in enumerate(list(rows)[:count]):
        out[i] = row
    return out.tobytes()


def light_uniforms(lights, count: int) -> dict:
    """The light arrays every shading program reads (hp_light_*): position + kind code,
    direction + cos(outer cone), radiance + cos(inner cone), for the first ``count``."""
    lights = list(lights)[:count]
    positions, directions, radiance = [], [], []
    for light in lights:
        half = light.spot_angle / 2.0
        outer = math.cos(half)
        inner = math.cos(half * (1.0 - min(max(light.spot_blend, 0.0), 1.0)))
        positions.append((*light.position, float(LIGHT_KINDS[light.kind])))
        directions.append((*light.direction, outer))
        radiance.append((*light.radiance, inner))
    return {"hp_light_count": len(lights), "hp_light_position": vec4_array(positions, count),
            "hp_light_direction": vec4_array(directions, count), "hp_light_radiance": vec4_array(radiance, count)}
