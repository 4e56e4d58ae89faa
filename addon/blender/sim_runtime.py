"""The live strand simulation of each Curves object whose Simulation is on, and the positions
that hair_export.object_strands -- the one reader behind the overlay, headless renders and
exports -- puts in place of the curves' own.

Per object (ObjectSim): a Simulation (addon/sim) with every curve as a guide, and the poses it
steps between, one per frame -- the evaluated curves in world space (so the object's transform,
armatures and Deform Curves on Surface all move the roots), the world matrix, and the collider
meshes fitted in world space. The solver works in world space: its rest shape is the start
frame's world points, so its lengths are the world's whatever the object's scale, and the head's
turn for the root frames is the world matrix relative to the start frame's. What goes back to
Blender is in object space (a baked frame is too, sim_cache.py), with the roots the evaluated
curves' own: they are pinned there, and the world -> object round trip would only add rounding.

A frame's pose needs the scene evaluated at that frame. Going to a frame whose earlier poses
were never seen (a jump ahead, a file opened mid-timeline, a headless render) replays them
with ``scene.frame_set`` and comes back; while Blender draws that is not allowed, so the object
waits in ``PENDING`` for live_updates' timer and shows its rest pose meanwhile. Edits of a
simulated object, a collider or the wind object forget the poses (``note_updates``).

The backend is chosen in ``solver_backend`` alone; any GPU error steps the rest of that
simulation with the numpy reference, and ``status`` says so."""
from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass, field
from typing import Optional

import bpy
import numpy as np

from ..sim.params import SimError
from ..sim.simulation import HeadPose, SimGroup, Simulation
from ..jobs.sim_cache import frame_files, frame_path, read_frame
from ..strands import HairError, StrandSet
from .hair_io import curve_positions
from .sim_colliders import FieldCache
from .sim_scene import (cache_folder, collider_objects, frames_per_second, sim_params,
                        simulation_settings, start_frame, wind_axis)

POSE_BYTES = 256 << 20      # poses kept per object; past it, those before the simulated frame go


@dataclass
class Pose:
    """One frame of the scene as the solver sees it."""

    matrix: np.ndarray          # the object's matrix_world, 4x4 float64
    points: np.ndarray          # the evaluated curves in world space, (P, 3) float32
    colliders: np.ndarray       # (C, 8) float32 world capsule rows
    fields: tuple               # collisions.FieldPose per collider mesh that collides as a field
    wind: Optional[tuple]       # the wind object's direction, None without one


class ReplayNeeded(Exception):
    """Poses of frames never seen are needed where the frame may not be changed."""


class _MissingPose(Exception):
    """The Simulation asked for a frame's pose that is not stored (raised before it steps)."""

    def __init__(self, frame: int):
        super().__init__(frame)
        self.frame = frame


@dataclass
class ObjectSim:
    """One object's live simulation: its poses by frame and the Simulation stepping between
    them, rebuilt when its key (parameters, frame rate, start, backend) changes."""

    poses: dict = field(default_factory=dict)       # frame -> Pose
    offsets: Optional[np.ndarray] = None
    colliders: tuple = ()                           # the collider objects' names, in row order
    wind: Optional[str] = None                      # the wind object's name
    sim: Optional[Simulation] = None
    key: Optional[tuple] = None
    note: str = ""                                  # the backend's fallback, if any
    error: str = ""
    field_cache: FieldCache = field(default_factory=FieldCache)   # the collider meshes' fields

    def record(self, obj, depsgraph, frame: int, colliders: list, edited: bool = True) -> np.ndarray:
        """Store the pose at ``frame`` from ``depsgraph`` (evaluated there); the evaluated
        curves' positions in object space. Other curves, colliders or wind object than before
        are an edit (everything known is forgotten) at the frame shown; at a replayed frame
        (``edited`` False) other curves change in number over time, which no simulation can
        follow."""
        evaluated = obj.evaluated_get(depsgraph)
        local, offsets = curve_positions(evaluated.data)
        names = tuple(c.name_full for c in colliders)
        wind = getattr(obj.hair_preview.simulation.wind_object, "name_full", None)
        if self.offsets is None or not np.array_equal(offsets, self.offsets):
            if not edited and self.offsets is not None:
                raise HairError(f"object {obj.name!r}: simulation: its curves are {len(offsets) - 1} at frame "
                                f"{frame} and {len(self.offsets) - 1} at another; a simulation needs the same "
                                f"curves every frame")
            self.forget()
        elif (names, wind) != (self.colliders, self.wind):
            self.forget()
        self.offsets, self.colliders, self.wind = offsets, names, wind
        matrix = np.array(evaluated.matrix_world, np.float64)
        world = StrandSet(points=local, offsets=offsets).transformed(matrix).points
        capsules, fields = self.field_cache.colliders(colliders, depsgraph)
        self.poses[frame] = Pose(matrix, world, capsules, fields, wind_axis(obj, depsgraph))
        self._trim()
        return local

    def _trim(self) -> None:
        if self.sim is None or sum(p.points.nbytes for p in self.poses.values()) <= POSE_BYTES:
            return
        keep = self.sim.start
        self.poses = {f: p for f, p in self.poses.items() if f >= self.sim.frame or f == keep}

    def head_pose(self, frame: int, start_inverse: np.ndarray) -> HeadPose:
        pose = self.poses.get(frame)
        if pose is None:
            raise _MissingPose(frame)
        return HeadPose(pose.matrix @ start_inverse, points=[pose.points], colliders=pose.colliders,
                        fields=pose.fields)

    def ensure(self, obj, scene, backend: str) -> None:
        """A Simulation for the object's settings now (rebuilt when they changed)."""
        start = start_frame(obj, scene)
        params = sim_params(obj, scene, self.poses[start].wind)
        key = (params, frames_per_second(scene), start, backend)
        if self.sim is not None and key == self.key:
            return
        self.release()
        self.note = ""
        try:
            self.sim = self._simulation(obj.name, key, backend)
        except Exception as exc:  # noqa: BLE001 - any GPU failure: the reference, said in status
            if backend != "numpy":
                self.fall_back(obj.name, key, exc)
                return
            if isinstance(exc, SimError):
                raise HairError(f"object {obj.name!r}: simulation: {exc}") from None
            raise
        self.key = key

    def _simulation(self, name: str, key: tuple, backend: str) -> Simulation:
        params, fps, start, _ = key
        pose = self.poses[start]
        start_inverse = inverse(pose.matrix, name)
        guides = StrandSet(points=pose.points, offsets=self.offsets, name=name)
        return Simulation([SimGroup(name, guides, params)], fps, lambda f: self.head_pose(f, start_inverse),
                          start=start, backend=backend, measure=False)

    def fall_back(self, name: str, key: tuple, exc: BaseException) -> None:
        """The numpy reference in place of a GPU solver that failed with ``exc``."""
        self.release()
        try:
            self.sim = self._simulation(name, key, "numpy")
        except SimError as numpy_exc:
            raise HairError(f"object {name!r}: simulation: {numpy_exc}") from None
        self.key = key
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        self.note = f"the GPU solver failed ({reason}); the numpy reference steps instead"

    def go(self, obj, scene, frame: int, replay: bool) -> None:
        """Bring the simulation to ``frame``, replaying the poses it lacks (ReplayNeeded when
        ``replay`` is False)."""
        while True:
            try:
                self.sim.goto(frame)
                return
            except _MissingPose as missing:
                sweep(scene, obj, range(missing.frame, frame + 1), replay)
            except Exception as exc:  # noqa: BLE001 - any GPU failure: the reference, said in status
                if self.sim.backend != "gpu":
                    raise
                self.fall_back(obj.name, self.key, exc)

    def forget(self) -> None:
        self.poses.clear()
        self.release()

    def release(self) -> None:
        if self.sim is not None:
            self.sim.release()
        self.sim, self.key = None, None


RUNTIME: dict = {}          # object name_full -> ObjectSim
PENDING: set = set()        # object names waiting for a replay outside drawing
_REPLAYING = [False]


def solver_backend(settings) -> str:
    """The Simulation backend for an object's settings: the numpy reference when asked, else
    "auto" (the GPU where it has compute shaders)."""
    return "numpy" if settings.solver == "CPU" else "auto"


def inverse(matrix: np.ndarray, name: str) -> np.ndarray:
    det = float(np.linalg.det(matrix[:3, :3]))
    if det == 0.0 or not np.isfinite(det):
        raise HairError(f"object {name!r}: simulation: the object's scale is zero")
    return np.linalg.inv(matrix)


def replaying() -> bool:
    """Whether the frame changes now are this module's (or a bake's) own."""
    return _REPLAYING[0]


@contextlib.contextmanager
def own_frame_changes(scene):
    """Frame changes made inside the block are this module's own (the handlers leave them
    alone); the scene is back at its frame afterwards."""
    before, frame, subframe = _REPLAYING[0], scene.frame_current, scene.frame_subframe
    _REPLAYING[0] = True
    try:
        yield
    finally:
        scene.frame_set(frame, subframe=subframe)
        _REPLAYING[0] = before


def sweep(scene, obj, frames, replay: bool) -> None:
    """Evaluate the scene at each of ``frames`` the object has no pose for and store them."""
    if not replay:
        raise ReplayNeeded()
    entry = RUNTIME.setdefault(obj.name_full, ObjectSim())
    colliders = collider_objects(scene)
    with own_frame_changes(scene):
        for frame in frames:
            if frame not in entry.poses:
                scene.frame_set(frame)
                entry.record(obj, bpy.context.evaluated_depsgraph_get(), frame, colliders, edited=False)


def advance(obj, depsgraph, replay: bool = True):
    """Bring the object's simulation to the scene's frame: (its ObjectSim, the evaluated
    positions in object space), or None when the object shows its curves' own points (its
    simulation is off, or the frame is at or before the start). ReplayNeeded as ``sweep``;
    a HairError is also kept in the ObjectSim for ``status``."""
    settings = simulation_settings(obj)
    key = obj.name_full
    if settings is None:
        drop(key)
        return None
    scene = depsgraph.scene
    frame, start = scene.frame_current, start_frame(obj, scene)
    if frame < start:
        PENDING.discard(key)
        return None
    entry = RUNTIME.setdefault(key, ObjectSim())
    entry.error = ""
    try:
        local = entry.record(obj, depsgraph, frame, collider_objects(scene))
        if frame == start:                  # the rest pose, kept for the frames that follow
            PENDING.discard(key)
            return None
        if start not in entry.poses:
            sweep(scene, obj, [start], replay)
        entry.ensure(obj, scene, solver_backend(settings))
        entry.go(obj, scene, frame, replay)
    except HairError as exc:
        entry.error = str(exc)
        raise
    PENDING.discard(key)
    return entry, local


def simulated_positions(obj, depsgraph, replay: bool = True, use_bake: bool = True):
    """The object-space points (P, 3) float32 to show for ``obj`` at the scene's frame: its
    baked frame (``use_bake``) or its live simulation; None for the curves' own (the
    simulation is off, the frame is at or before the start, or -- ``replay`` False -- the
    frames before it wait for a replay: ``PENDING``)."""
    settings = simulation_settings(obj)
    if settings is None:
        drop(obj.name_full)
        return None
    if use_bake:
        baked = baked_positions(obj, depsgraph)
        if baked is not None:
            return baked
    try:
        state = advance(obj, depsgraph, replay)
    except ReplayNeeded:
        PENDING.add(obj.name_full)
        return None
    if state is None:
        return None
    entry, local = state
    points = entry.sim.group_points()[0].astype(np.float64)
    m = inverse(entry.poses[depsgraph.scene.frame_current].matrix, obj.name)
    out = (points @ m[:3, :3].T + m[:3, 3]).astype(np.float32)
    roots = entry.offsets[:-1]
    out[roots] = local[roots]
    return out


def baked_positions(obj, depsgraph):
    """The object's baked points at the scene's frame, or None when that frame is not baked."""
    folder = cache_folder(obj, required=False)
    frame = depsgraph.scene.frame_current
    path = frame_path(folder, frame) if folder is not None else None
    if path is None or not os.path.isfile(path):
        return None
    _, offsets = curve_positions(obj.evaluated_get(depsgraph).data)
    return read_frame(path, offsets, frame)


def advance_scene(scene, depsgraph) -> list:
    """After a frame change: each simulated object of the scene brought to the frame where its
    poses are known (the rest wait in PENDING); their names, since their strands moved. An
    error stays in the object's ObjectSim for ``status``; its next read raises it."""
    keys = []
    for obj in [o for o in scene.objects if simulation_settings(o) is not None]:
        keys.append(obj.name_full)
        with contextlib.suppress(HairError):
            try:
                advance(obj, depsgraph, replay=False)
            except ReplayNeeded:
                PENDING.add(obj.name_full)
    return keys


def replay_pending() -> list:
    """Replay what the objects in PENDING wait for (from a timer: not while Blender draws);
    their names."""
    keys = sorted(PENDING)
    PENDING.clear()
    if not keys:
        return []
    depsgraph = bpy.context.evaluated_depsgraph_get()
    done = []
    for key in keys:
        obj = bpy.data.objects.get(key)
        if obj is None:
            continue
        with contextlib.suppress(HairError):       # kept for status; the object's read raises it
            advance(obj, depsgraph, replay=True)
        done.append(key)
    return done


def note_updates(updates) -> list:
    """Forget the poses of every simulation an edit touched (a simulated object's geometry or
    transform, a collider's, the wind object's); the simulated objects' names."""
    moved = set()
    for update in updates:
        id_ = getattr(update.id, "original", update.id)
        if isinstance(id_, bpy.types.Object) and (update.is_updated_geometry or update.is_updated_transform):
            moved.add(id_.name_full)
    touched = []
    for key, entry in RUNTIME.items():
        if key in moved or entry.wind in moved or moved.intersection(entry.colliders):
            entry.forget()
            touched.append(key)
    return touched


def drop(key: str) -> None:
    entry = RUNTIME.pop(key, None)
    if entry is not None:
        entry.forget()
    PENDING.discard(key)


def prune() -> None:
    """Drop the simulations of deleted objects."""
    for key in [k for k in RUNTIME if bpy.data.objects.get(k) is None]:
        drop(key)


def forget_all() -> None:
    for key in list(RUNTIME):
        drop(key)
    PENDING.clear()


def status(obj, scene) -> str:
    """One line for the panel: what the object shows at the scene's frame and from what."""
    settings = simulation_settings(obj)
    if settings is None:
        return "off" if obj.type == "CURVES" else "only Curves objects simulate"
    frame = scene.frame_current
    try:
        folder = cache_folder(obj, required=False)
        baked = frame_files(folder) if folder is not None else {}
    except HairError as exc:
        return f"cache folder: {exc.message}"
    entry = RUNTIME.get(obj.name_full)
    if frame in baked:
        return f"frame {frame}: baked ({len(baked)} frames in the cache)"
    if entry is not None and entry.error:
        return entry.error
    if frame <= start_frame(obj, scene):
        return f"frame {frame}: the rest pose (the simulation starts at frame {start_frame(obj, scene)})"
    if obj.name_full in PENDING:
        return f"frame {frame}: replaying the frames since the start"
    if entry is None or entry.sim is None or entry.sim.frame != frame:
        return f"frame {frame}: not simulated yet"
    line = f"frame {frame}: simulated ({entry.sim.backend})"
    notes = ([entry.note] if entry.note else []) + list(entry.sim.notes)
    return "; ".join([line] + notes)
