"""Head motions for assets without an animation (``simulate --motion``): named presets that
move the head about a pivot, each with an optional amplitude and period.

SPEC is ``NAME[:AMPLITUDE[:PERIOD]]``: ``shake`` (turns about the up axis and back,
amplitude in degrees), ``turn`` (turns once by the amplitude over the period and holds),
``jump`` (bounces along the up axis, amplitude in metres), ``teleport`` (jumps the amplitude in
metres sideways at t = period, in one frame), ``still``."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import SimError

PRESETS = {"still": (0.0, 1.0), "shake": (30.0, 0.6), "turn": (90.0, 1.0), "jump": (0.1, 0.8),
           "teleport": (0.5, 0.5)}
ANGULAR = ("still", "shake", "turn")     # amplitude in degrees; the others' in metres
MAX_DEGREES = 3600.0                     # ten turns
MAX_METRES = 1e4                         # 10 km, 1e6 TressFX centimetres: float32 still holds a strand there
MIN_PERIOD, MAX_PERIOD = 1e-3, 1e6       # seconds


@dataclass(frozen=True)
class Motion:
    name: str
    amplitude: float
    period: float
    up: tuple               # unit up axis of the asset
    pivot: tuple            # the head's centre (scene units)
    units_per_metre: float = 1.0

    def matrix(self, t: float) -> np.ndarray:
        """Head space -> world at time ``t`` seconds (4x4 float64)."""
        up, pivot = np.asarray(self.up, np.float64), np.asarray(self.pivot, np.float64)
        phase = t / self.period
        m = np.eye(4)
        if self.name in ("shake", "turn"):
            if self.name == "shake":
                angle = math.radians(self.amplitude) * math.sin(2.0 * math.pi * phase)
            else:
                s = min(max(phase, 0.0), 1.0)
                angle = math.radians(self.amplitude) * s * s * (3.0 - 2.0 * s)
            m[:3, :3] = axis_rotation(up, angle)
            m[:3, 3] = pivot - m[:3, :3] @ pivot
        elif self.name == "jump":
            m[:3, 3] = up * (self.amplitude * self.units_per_metre * abs(math.sin(math.pi * phase)))
        elif self.name == "teleport" and t >= self.period:
            side = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
            m[:3, 3] = side / np.linalg.norm(side) * (self.amplitude * self.units_per_metre)
        return m


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / max(float(np.linalg.norm(axis)), 1e-20)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def parse_motion(spec: str, up, pivot, units_per_metre: float = 1.0) -> Motion:
    """A Motion from ``NAME[:AMPLITUDE[:PERIOD]]``; SimError naming the spec when it is bad."""
    parts = (spec or "still").split(":")
    name = parts[0].strip().lower()
    if name not in PRESETS or len(parts) > 3:
        raise SimError(f"motion {spec!r}: expected NAME[:AMPLITUDE[:PERIOD]] with NAME one of "
                       f"{', '.join(PRESETS)}")
    values = list(PRESETS[name])
    for i, text in enumerate(parts[1:]):
        try:
            values[i] = float(text)
        except ValueError:
            raise SimError(f"motion {spec!r}: {text!r} is not a number") from None
    amplitude, period = values
    limit, unit = (MAX_DEGREES, "degrees") if name in ANGULAR else (MAX_METRES, "metres")
    if not (math.isfinite(amplitude) and abs(amplitude) <= limit):
        raise SimError(f"motion {spec!r}: the amplitude must be within +-{limit:g} {unit}, got {amplitude:g}")
    if not (math.isfinite(period) and MIN_PERIOD <= period <= MAX_PERIOD):
        raise SimError(f"motion {spec!r}: the period must be {MIN_PERIOD:g}..{MAX_PERIOD:g} seconds, got {period:g}")
    return Motion(name, amplitude, period, tuple(float(x) for x in up), tuple(float(x) for x in pivot),
                  float(units_per_metre))
