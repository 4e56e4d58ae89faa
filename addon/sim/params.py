"""Simulation parameters: the TressFX set (.tfxsim names mapped), wind, collisions and the
solver's own limits; profiles that blend; clamping that says what it changed.

Lengths and accelerations are in metres and m/s^2; ``in_scene_units`` scales them for a scene
measured in other units (TressFX assets are in centimetres).

What the shares mean at every frame rate and step (so a groom is tuned once):
- ``damping`` d: the share of the velocity lost per 1/60 s, the TressFX 3 value at 60 fps with
  one step; a substep of h seconds keeps (1 - d)^(60 h) of it (``velocity_kept``), so the energy
  lost per second is the same at any fps and substep count (TressFX 4.1 normalises it likewise).
- a stiffness s (global, local, length): the share of its constraint's violation one 1/60 s step
  of one iteration removes -- TressFX's meaning at 60 fps -- taken as the compliance
  alpha = (1/60 s)^2 (1/s - 1) (``compliance``, unit mass per vertex). The solver is XPBD (Macklin,
  Mueller and Chentanez 2016): one constraint alone at rest under gravity g settles alpha g from
  its goal whatever the step and the iteration count; s = 1 is rigid (alpha 0), s = 0 turns the
  constraint off. A .tfxsim's stiffnesses keep their TressFX meaning at the assets' 60 fps."""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

MAX_ITERATIONS = 50
MAX_SUBSTEPS = 32
MAX_VERTICES = 64                  # the GPU step's work group: 64 threads, 64 / N strands padded to N
# What the CLI and the project files may ask for, checked before any work. Every bound keeps the
# float32 solver in normal numbers: a substep of (1/MAX_FPS)/MAX_SUBSTEPS = 3e-6 s to 1/MIN_FPS =
# 1000 s, its square and the squared distances of points within MAX_COORDINATE of the origin
# (1e12) far from float32's 1.2e-38 and 3.4e38.
MIN_FPS, MAX_FPS = 1e-3, 1e4       # frames per second: a frame of 1000 s to 0.1 ms
MAX_ACCELERATION = 1e4             # m/s^2, gravity and wind: a thousand g
MAX_COORDINATE = 1e6               # scene units: a collision sphere's centre (each axis) and radius


STIFFNESS_STEP = 1.0 / 60.0        # the step (s) a stiffness share and the damping are defined at


def compliance(stiffness: float) -> float:
    """XPBD compliance (s^2, unit mass) of a stiffness share: what one 1/60 s step removes."""
    s = min(max(float(stiffness), 0.0), 1.0)
    return math.inf if s <= 0.0 else STIFFNESS_STEP ** 2 * (1.0 / s - 1.0)


def velocity_kept(damping: float, h: float) -> float:
    """The share of the velocity a substep of ``h`` seconds keeps: (1 - d)^(60 h)."""
    d = min(max(float(damping), 0.0), 1.0)
    return 0.0 if d >= 1.0 else math.exp(math.log1p(-d) * h / STIFFNESS_STEP)


class SimError(ValueError):
    """A simulation input that cannot run: says what and where."""


@dataclass(frozen=True)
class SimParams:
    damping: float = 0.1                    # share of the velocity lost per 1/60 s, 0..1 (velocity_kept)
    global_stiffness: float = 0.2           # pull toward the rest pose carried by the head, 0..1 (compliance)
    global_range: float = 0.3               # share of each strand from the root that the pull reaches
    local_stiffness: float = 0.5            # pull of each segment toward its rest bend, 0..1
    local_iterations: int = 3
    local_damping: float = 0.9              # share of the local shape's moves not kept as velocity (constraints.py)
    length_iterations: int = 3
    length_stiffness: float = 1.0
    inextensible: bool = True               # a follow-the-leader pass after the length iterations
    ftl_damping: float = 0.9                # its velocity correction (DFTL), 0..1
    gravity: float = 9.82                   # m/s^2
    gravity_direction: tuple = (0.0, 0.0, -1.0)
    wind_direction: tuple = (1.0, 0.0, 0.0)
    wind_strength: float = 0.0              # m/s^2 on a strand across the wind
    wind_turbulence: float = 0.0            # 0..1: share of the wind that varies per strand and step
    wind_seed: int = 0
    vsp_coefficient: float = 0.5            # velocity shock propagation: share of the head's motion given
    vsp_threshold: float = 500.0            # root acceleration (m/s^2) past which the whole strand follows
    vsp_speed: float = 10.0                 # root speed (m/s) past which it does too: a teleport spread over substeps
    max_speed: float = 30.0                 # m/s: faster vertices are slowed (keeps the energy bounded)
    substeps: int = 2                       # the knee of error against time (bench_sim.py --sweep, ponytail)
    max_substep: float = 1.0 / 240.0        # s: more substeps where a frame's would be longer (substeps_for)
    collisions: bool = True
    friction: float = 0.4                   # collisions: tangential step removed per unit depth (TressFX 4.1's)
    collision_margin: float = 0.001         # m: how far outside a collider's surface the hair is kept
    units_per_metre: float = 1.0            # scene units of one metre (lengths above are scaled by it)

    def in_scene_units(self, units_per_metre: float) -> "SimParams":
        return replace(self, units_per_metre=float(units_per_metre))

    def clamped(self, frame_seconds: float) -> tuple:
        """(params within the solver's stable ranges, notes saying what was changed and why).
        Long steps need no clamp: every constraint is a projection and the speed limit bounds
        the energy (measured stable from 1/240 s to 1/2 s per step, tests/test_sim.py)."""
        if not (isinstance(frame_seconds, (int, float)) and math.isfinite(frame_seconds) and frame_seconds > 0):
            raise SimError(f"the time step must be finite and > 0 seconds, got {frame_seconds}")
        notes, changes = [], {}
        for name, hi in (("damping", 1.0), ("global_stiffness", 1.0), ("global_range", 1.0),
                         ("local_stiffness", 1.0), ("length_stiffness", 1.0), ("wind_turbulence", 1.0),
                         ("vsp_coefficient", 1.0), ("ftl_damping", 1.0), ("local_damping", 1.0)):
            value = float(getattr(self, name))
            fixed = 0.0 if not math.isfinite(value) else min(max(value, 0.0), hi)
            if fixed != value:
                changes[name] = fixed
                notes.append(f"{name} {value:g} clamped to {fixed:g} (0..{hi:g})")
        for name, hi in (("local_iterations", MAX_ITERATIONS), ("length_iterations", MAX_ITERATIONS)):
            value = int(getattr(self, name))
            fixed = min(max(value, 0), hi)
            if fixed != value:
                changes[name] = fixed
                notes.append(f"{name} {value} clamped to {fixed} (0..{hi})")
        for name in ("gravity", "wind_strength", "vsp_threshold", "vsp_speed", "max_speed", "units_per_metre",
                     "friction", "collision_margin"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise SimError(f"{name} must be finite and >= 0, got {value}")
        substeps = min(max(int(self.substeps), 1), MAX_SUBSTEPS)
        if substeps != self.substeps:
            notes.append(f"substeps {self.substeps} clamped to {substeps} (1..{MAX_SUBSTEPS})")
        needed = substeps_for(frame_seconds, substeps, self.max_substep)
        if needed != self.substeps:
            changes["substeps"] = needed
        return replace(self, **changes), notes


def substeps_for(frame_seconds: float, substeps: int, max_substep: float) -> int:
    """The substeps of a frame: at least ``substeps``, and enough that none is longer than
    ``max_substep`` seconds, at most MAX_SUBSTEPS. At the default 1/240 s a stiff groom's sag at
    24 fps is within 4 % of its sag at 240 fps (6.5 % at 1/120 s substeps: the iterations do not
    converge) and a whipping chain keeps its energy within 3 % (10 % lost at 1/120 s, where SHAKE
    finds no solution for its tip); tests/test_sim_physics.py."""
    if not (math.isfinite(max_substep) and max_substep > 0.0):
        raise SimError(f"max_substep must be finite and > 0 seconds, got {max_substep}")
    return min(max(substeps, math.ceil(frame_seconds / max_substep - 1e-9)), MAX_SUBSTEPS)


def check_fps(fps: float) -> float:
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and MIN_FPS <= fps <= MAX_FPS):
        raise SimError(f"{fps:g} frames per second is outside {MIN_FPS:g}..{MAX_FPS:g}")
    return float(fps)


TFXSIM_NAMES = {"damping": "damping", "stiffnessForLocalShapeMatching": "local_stiffness",
                "stiffnessForGlobalShapeMatching": "global_stiffness",
                "globalShapeMatchingEffectiveRange": "global_range",
                "lengthConstraintIterations": "length_iterations",
                "localShapeMatchingIterations": "local_iterations", "gravityMagnitude": "gravity",
                "windMagnitude": "wind_strength"}


# SimParams fields a .tfxsim or a .tfxproj line may set that are refused outside their range (the
# others, stiffness and damping shares, are clamped to 0..1 with a note: SimParams.clamped).
FILE_RANGES = {"local_iterations": (0, MAX_ITERATIONS), "length_iterations": (0, MAX_ITERATIONS),
               "gravity": (0.0, MAX_ACCELERATION), "wind_strength": (0.0, MAX_ACCELERATION)}


def file_value(name: str, value) -> float | int:
    """A .tfxsim / .tfxproj value for the setting ``name`` (its .tfxsim name) as SimParams takes
    it: finite, a whole number for the iteration counts, within FILE_RANGES; SimError saying
    which setting and the range otherwise."""
    field_name = TFXSIM_NAMES[name]
    whole = field_name.endswith("_iterations")
    try:
        number = float(value.split()[0]) if isinstance(value, str) else float(value)
    except (ValueError, IndexError, OverflowError):
        raise SimError(f"{name} needs a number, got {value!r}") from None
    lo, hi = FILE_RANGES.get(field_name, (-math.inf, math.inf))
    if not math.isfinite(number) or (whole and number != math.floor(number)) or not lo <= number <= hi:
        what = "a whole number" if whole else "a finite number"
        bounds = f" in {lo:g}..{hi:g}" if math.isfinite(hi) else ""
        shown = repr(value) if isinstance(value, str) else f"{number:g}"
        raise SimError(f"{name} must be {what}{bounds}, got {shown}")
    return int(number) if whole else number


def from_tfxsim(sim, base: SimParams = SimParams(), project_settings: dict | None = None) -> SimParams:
    """SimParams from a parsed .tfxsim (formats.tressfx.SimSettings) over ``base``; the
    project's own lines (iterations in a .tfxproj) override the file's. Each value is checked
    (file_value): SimError naming the setting."""
    params = replace(base, **{TFXSIM_NAMES[f.name]: file_value(f.name, getattr(sim, f.name))
                              for f in fields(sim) if f.name in TFXSIM_NAMES})
    return with_project_settings(params, project_settings)


def with_project_settings(params: SimParams, project_settings: dict | None) -> SimParams:
    """``params`` with a .tfxproj's own setting lines (those with a .tfxsim name) over it."""
    values = {TFXSIM_NAMES[name]: file_value(name, text) for name, text in (project_settings or {}).items()
              if name in TFXSIM_NAMES}
    return replace(params, **values)


PROFILES = {
    "dry": SimParams(),
    "wet": SimParams(damping=0.35, global_stiffness=0.05, global_range=0.2, local_stiffness=0.2,
                     gravity=9.82 * 1.5),
    "stiff": SimParams(damping=0.2, global_stiffness=0.6, global_range=0.8, local_stiffness=0.9,
                       local_iterations=6, length_iterations=4),
}
BLENDED = ("damping", "global_stiffness", "global_range", "local_stiffness", "length_stiffness", "gravity",
           "wind_strength", "wind_turbulence", "vsp_coefficient")
ROUNDED = ("local_iterations", "length_iterations", "substeps")


def blend(weights: dict, base: SimParams | None = None) -> SimParams:
    """A weighted mix of profiles (names in PROFILES or SimParams): the continuous values
    averaged, the iteration counts rounded up from their average, the rest from ``base``
    (the first profile when None)."""
    items = [(PROFILES[k] if isinstance(k, str) else k, float(w)) for k, w in weights.items()]
    if not items or any(not math.isfinite(w) or w < 0 for _, w in items):
        raise SimError(f"profile weights must be finite and >= 0, got {weights}")
    total = sum(w for _, w in items)
    if total <= 0:
        raise SimError("profile weights sum to 0")
    mixed = {name: sum(getattr(p, name) * w for p, w in items) / total for name in BLENDED}
    mixed.update({name: math.ceil(sum(getattr(p, name) * w for p, w in items) / total - 1e-9) for name in ROUNDED})
    return replace(base or items[0][0], **mixed)


@dataclass(frozen=True)
class Collider:
    """A sphere (``b`` None) or a capsule from ``a`` (``radius``) to ``b`` (``radius_b``, None:
    the same), in the rest (head) space."""
    a: tuple
    radius: float
    b: tuple | None = None
    radius_b: float | None = None

    def __post_init__(self):
        radii = [self.radius, self.radius if self.radius_b is None else self.radius_b]
        numbers = list(self.a) + list(self.b or ()) + radii
        if not all(math.isfinite(float(x)) and abs(float(x)) <= MAX_COORDINATE for x in numbers) \
                or min(radii) < 0:
            raise SimError(f"a collider needs coordinates within +-{MAX_COORDINATE:g} and a radius in "
                           f"0..{MAX_COORDINATE:g} scene units, got {self}")


def colliders_from_spheres(spheres) -> list:
    """The .tfxproj's ``collision_sphere`` lines (x, y, z, radius) as Colliders."""
    return [Collider(tuple(float(x) for x in s[:3]), float(s[3])) for s in spheres]
