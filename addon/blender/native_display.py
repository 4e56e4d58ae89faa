"""Blender's own drawing of the strands the preview replaces: while a Curves object's preview is
on (and the scene's overlay), its display type is Bounds, so Blender's Solid strands do not show
between ours; it gets its own display type back when the preview or the overlay goes off, when
the add-on unregisters, before a file loads and while a file is saved (the file holds it).

The properties may not have update callbacks (properties.py), so a timer (``INTERVAL``) syncs
the scene shown. What to restore lives in Python memory only, keyed by compat.object_identity
(session_uid: kept across undo, never reused in a session; the full name in Blender 3.4). An
object's display type is taken as its own when it is first hidden; one set while hidden (by the user, or by an undo step from before the hiding) becomes
the one restored. An undo or redo that brings back a step holding our Bounds leaves the object
hidden by us, so the next sync restores or keeps it. Autosaves skip the save handlers and hold
Bounds. Linked (library) objects are left alone: their settings cannot be edited here.

Particle hair is not hidden: its strands belong to the emitter mesh, whose display type hides
the head too, and the particle settings' display method 'NONE' skips the evaluated path cache
that the preview converts (the conversion then finds no strands)."""
import bpy
from bpy.app.handlers import persistent

from . import compat

HIDDEN = "BOUNDS"
INTERVAL = 0.25      # seconds between syncs: a toggled preview shows within a quarter second


class NativeDisplay:
    """``originals``: identity -> the display type to restore (kept until a file loads, for
    undo); ``hidden``: the identities whose object we set to Bounds."""

    def __init__(self):
        self.originals: dict = {}
        self.hidden: set = set()

    def wanted(self, scene) -> dict:
        """identity -> object: the scene's editable Curves objects with their preview on,
        none while the scene's overlay is off."""
        if not scene.hair_preview.enabled:
            return {}
        return {compat.object_identity(o): o for o in scene.objects
                if o.type == "CURVES" and o.library is None and o.hair_preview.enabled}

    def sync(self, scene) -> None:
        wanted = self.wanted(scene)
        for uid, obj in wanted.items():
            self._hide(uid, obj)
        if self.hidden - wanted.keys():
            objects = _objects_by_identity()
            for uid in self.hidden - wanted.keys():
                self._restore(uid, objects.get(uid))

    def _hide(self, uid, obj) -> None:
        if uid in self.hidden and obj.display_type == HIDDEN:
            return
        self.originals[uid] = obj.display_type
        self.hidden.add(uid)
        obj.display_type = HIDDEN

    def _restore(self, uid, obj) -> None:
        """Give ``obj`` its display type back, unless someone changed it from our Bounds."""
        self.hidden.discard(uid)
        if obj is not None and obj.display_type == HIDDEN:
            obj.display_type = self.originals[uid]

    def restore_all(self) -> None:
        objects = _objects_by_identity()
        for uid in list(self.hidden):
            self._restore(uid, objects.get(uid))

    def after_undo(self) -> None:
        """Objects we hid once that an undo step brings back as Bounds: that Bounds is ours."""
        for uid, obj in _objects_by_identity().items():
            if uid in self.originals and obj.display_type == HIDDEN:
                self.hidden.add(uid)

    def forget(self) -> None:
        self.originals.clear()
        self.hidden.clear()


def _objects_by_identity() -> dict:
    return {compat.object_identity(o): o for o in bpy.data.objects}


NATIVE = NativeDisplay()


def sync(scene) -> None:
    """Hide the strands of ``scene``'s previewed Curves objects; restore every other we hid."""
    NATIVE.sync(scene)


def restore_all() -> None:
    """Every object we hid gets its own display type back (kept in memory for a later sync)."""
    NATIVE.restore_all()


def _context_scene():
    return getattr(bpy.context, "scene", None)


def _tick():
    scene = _context_scene()
    if scene is not None:
        NATIVE.sync(scene)
    return INTERVAL


@persistent
def _on_save_pre(*_args):
    NATIVE.restore_all()


@persistent
def _on_save_post(*_args):
    """Hide again at once (a failed save is hidden again by the next tick)."""
    scene = _context_scene()
    if scene is not None:
        NATIVE.sync(scene)


@persistent
def _on_load_pre(*_args):
    """Restore, then forget: a load that fails keeps the file open as it was."""
    NATIVE.restore_all()
    NATIVE.forget()


@persistent
def _on_undo(*_args):
    NATIVE.after_undo()


HANDLERS = (("save_pre", _on_save_pre), ("save_post", _on_save_post), ("load_pre", _on_load_pre),
            ("undo_post", _on_undo), ("redo_post", _on_undo))


def register():
    for name, handler in HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if handler not in handlers:
            handlers.append(handler)
    if not bpy.app.timers.is_registered(_tick):
        bpy.app.timers.register(_tick, first_interval=INTERVAL, persistent=True)


def unregister():
    """Restore first, so Blender draws the strands again whatever else fails to unregister."""
    NATIVE.restore_all()
    NATIVE.forget()
    if bpy.app.timers.is_registered(_tick):
        bpy.app.timers.unregister(_tick)
    for name, handler in HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        while handler in handlers:
            handlers.remove(handler)
