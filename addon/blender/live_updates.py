"""Which hair objects changed, from Blender's own handlers: ``depsgraph_update_post`` and
``frame_change_post`` mark the objects whose geometry or transform moved (edits, sculpt
strokes, geometry nodes, playback), ``undo_post``/``redo_post`` mark every object, and the
overlay converts an object to a StrandSet again only when it was marked. The renderer keeps
GPU state by versions, so a conversion decides which one moves: the same curves with the same
attributes bump ``positions_version`` (points rewritten in place), anything else ``version``
(rebuilt); identical data bumps nothing. ``load_pre`` forgets everything.

Simulated objects (sim_runtime) move on every frame change: the frame handler steps their
simulations there and marks them; frames they never saw are replayed from a timer, never while
Blender draws, and the frame changes of a replay are the simulation's own (left alone here)."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional

import bpy
import numpy as np
from bpy.app.handlers import persistent

from ..strands import HairError, StrandSet
from . import properties, sim_runtime
from .hair_export import object_strands
from .hair_io import hair_particle_systems
from .viewport_meshes import MESHES

ATTRIBUTES = ("thickness", "color", "transparency")


def object_key(obj) -> str:
    """The renderer's key for an object: its full name (library objects included)."""
    return obj.name_full


def is_hair(obj) -> bool:
    return obj.type == "CURVES" or bool(hair_particle_systems(obj))


def change_between(old: Optional[StrandSet], new: StrandSet) -> str:
    """'version' (topology or attributes differ), 'positions' (only the points moved) or
    'none' -- whole-array comparisons, no per-point loop."""
    if old is None or old.offsets.shape != new.offsets.shape or not np.array_equal(old.offsets, new.offsets):
        return "version"
    for name in ATTRIBUTES:
        a, b = getattr(old, name), getattr(new, name)
        if (a is None) != (b is None) or (a is not None and not np.array_equal(a, b)):
            return "version"
    return "none" if np.array_equal(old.points, new.points) else "positions"


@dataclass
class Record:
    """One hair object's last StrandSet and versions."""

    version: int = 0
    positions_version: int = 0
    strands: Optional[StrandSet] = None
    bbox: Optional[tuple] = None         # of the strands, for the lights' reference point
    dirty: bool = True
    error: Optional[str] = None
    conversions: int = 0


@dataclass
class Tracker:
    """Per object key: the record; ``changed_at``: when the last edit, light change or frame
    change arrived (time.monotonic), for the overlay's navigation mode."""

    records: dict = field(default_factory=dict)
    changed_at: float = float("-inf")
    pending: set = field(default_factory=set)   # particle hair keys waiting for a timer's conversion
    converting: bool = False   # our own conversion runs: the updates its operators post are its own
    object_count: int = -1     # len(bpy.data.objects) at the last prune

    def mark(self, key: str) -> None:
        record = self.records.get(key)
        if record is not None:
            record.dirty = True
        self.changed_at = time.monotonic()

    def mark_all(self) -> None:
        for record in self.records.values():
            record.dirty = True
        self.changed_at = time.monotonic()

    def note_updates(self, updates) -> None:
        """Mark what a depsgraph's updates touched: hair objects whose geometry or transform
        changed, the objects of changed hair data, and any light (a new frame either way)."""
        if self.converting:
            return
        data_users = None
        for update in updates:
            id_ = getattr(update.id, "original", update.id)
            if isinstance(id_, bpy.types.Object):
                if id_.type == "LIGHT":
                    self.changed_at = time.monotonic()
                elif update.is_updated_geometry or update.is_updated_transform:
                    self.mark(object_key(id_))
                    if id_.type == "MESH":
                        MESHES.changed()
            elif isinstance(id_, (bpy.types.Light, bpy.types.World)):
                self.changed_at = time.monotonic()
            elif update.is_updated_geometry and isinstance(id_, bpy.types.ID):
                if isinstance(id_, bpy.types.Mesh):
                    MESHES.changed()
                if data_users is None:
                    data_users = self._data_users()
                for key in data_users.get(id_.name_full, ()):
                    self.mark(key)

    def _data_users(self) -> dict:
        users: dict = {}
        for key in self.records:
            obj = bpy.data.objects.get(key)
            if obj is not None and obj.data is not None:
                users.setdefault(obj.data.name_full, []).append(key)
        return users

    def prune(self, force: bool = False) -> list:
        """Drop the records of deleted objects; their keys. Only when the number of objects
        changed (a deletion) unless ``force`` (undo): depsgraph updates come per sculpt step."""
        count = len(bpy.data.objects)
        if not force and count == self.object_count:
            return []
        self.object_count = count
        alive = {object_key(o) for o in bpy.data.objects if o.users}
        gone = [key for key in self.records if key not in alive]
        for key in gone:
            del self.records[key]
            self.pending.discard(key)
        return gone

    def strands(self, obj, depsgraph, convert_now: bool = True) -> Record:
        """The object's record, converted again first when it was marked. Particle hair
        converts through an operator, and a simulation replays frames, neither of which may run
        while Blender draws: ``convert_now=False`` leaves them to ``convert_pending`` (a timer)
        and keeps the last strands (a waiting simulation shows its rest pose)."""
        key = object_key(obj)
        record = self.records.setdefault(key, Record())
        if not record.dirty:
            return record
        if obj.type != "CURVES" and not convert_now:
            self.pending.add(key)
            return record
        record.dirty = False
        self.pending.discard(key)
        record.conversions += 1
        self.converting = True
        try:
            new = object_strands(obj, depsgraph, replay=convert_now, drawn=True)
        except HairError as exc:
            record.error = str(exc)
            return record
        finally:
            self.converting = False
        record.error = None
        change = change_between(record.strands, new)
        if change == "version":
            record.version += 1
            record.positions_version = 0
        elif change == "positions":
            record.positions_version += 1
        record.strands = new
        record.bbox = new.bbox() if new.strand_count else None
        return record

    def convert_pending(self) -> bool:
        """Convert the particle hair objects ``strands`` left for later; whether any was."""
        keys, self.pending = self.pending, set()
        depsgraph = bpy.context.evaluated_depsgraph_get() if keys else None
        done = False
        for key in keys:
            obj = bpy.data.objects.get(key)
            if obj is not None and key in self.records:
                self.strands(obj, depsgraph)
                done = True
        return done

    def clear(self) -> None:
        self.records.clear()
        self.pending.clear()
        self.changed_at = float("-inf")
        self.object_count = -1


TRACKER = Tracker()


def redraw_3d_views() -> None:
    for window in bpy.context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


def _convert_pending():
    replayed = sim_runtime.replay_pending()
    for key in replayed:
        TRACKER.mark(key)
    if TRACKER.convert_pending() or replayed:
        redraw_3d_views()
    return None


def request_pending_conversion() -> None:
    """Run ``convert_pending`` and the simulations' replays from a timer once Blender has
    finished drawing."""
    if (TRACKER.pending or sim_runtime.PENDING) and not bpy.app.timers.is_registered(_convert_pending):
        bpy.app.timers.register(_convert_pending, first_interval=0.0)


@persistent
def _on_depsgraph_update(_scene, depsgraph):
    TRACKER.note_updates(depsgraph.updates)
    for key in sim_runtime.note_updates(depsgraph.updates):
        TRACKER.mark(key)
    TRACKER.prune()
    sim_runtime.prune()


@persistent
def _on_frame_change(scene, depsgraph=None):
    if sim_runtime.replaying():
        return
    TRACKER.changed_at = time.monotonic()
    MESHES.changed()                 # armatures and animation move meshes without an edit
    if depsgraph is not None:
        TRACKER.note_updates(depsgraph.updates)
        for key in sim_runtime.advance_scene(scene, depsgraph):
            TRACKER.mark(key)
        request_pending_conversion()


@persistent
def _on_undo(*_args):
    TRACKER.prune(force=True)
    TRACKER.mark_all()
    MESHES.changed()
    sim_runtime.forget_all()


@persistent
def _on_load_pre(*_args):
    TRACKER.clear()
    MESHES.clear()
    sim_runtime.forget_all()


@persistent
def _on_load_post(*_args):
    properties.migrate_renamed(bpy.data.objects)


HANDLERS = (("depsgraph_update_post", _on_depsgraph_update), ("frame_change_post", _on_frame_change),
            ("undo_post", _on_undo), ("redo_post", _on_undo), ("load_pre", _on_load_pre),
            ("load_post", _on_load_post))


def register():
    for name, handler in HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if handler not in handlers:
            handlers.append(handler)


def unregister():
    for name, handler in HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        while handler in handlers:
            handlers.remove(handler)
    if bpy.app.timers.is_registered(_convert_pending):
        bpy.app.timers.unregister(_convert_pending)
    TRACKER.clear()
    MESHES.clear()
    sim_runtime.forget_all()
