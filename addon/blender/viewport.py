"""The 3D viewport overlay: a POST_VIEW draw handler that draws every visible hair object whose
preview is on, from the region's own camera, through one kept Renderer per window (a
``Session``). Two paths, chosen once per session:

- attached (Blender on OpenGL; attached.py): moderngl attaches to Blender's context inside
  the handler and the renderer draws straight into the bound framebuffer, depth-tested
  against the scene depth, with the GL state left as found;
- offscreen (Vulkan, Metal, OpenGL before Blender 4.2, or when attaching fails;
  ``HAIR_PREVIEW_OFFSCREEN=1`` forces it, ``=0`` attaches; offscreen.py): rendered on a thread
  of its own, composited through the gpu module.

Either way the colour is encoded for Blender's display-space overlays (its view transform
approximated by Standard). While the view moves, an edit runs or the timeline plays, frames use
the navigation settings (a share of the strands sized to the scene's navigation budget:
navigation_budget.py); once all has rested ``REST_SECONDS`` a timer redraws with the calibrated
share, and where that thinned any object, once more with every strand (full quality).
A failure (no moderngl, GL below 3.3, a context that cannot be made) is caught once, said in
``status()`` and remembered until the settings change or a file loads; nothing raises per
redraw. The renderer is imported on first use, so the add-on loads without moderngl."""
from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, replace
from typing import Optional

import bpy
import gpu
import numpy as np
from bpy.app.handlers import persistent

from ..strands import HairError
from . import compat, live_updates
from .live_updates import TRACKER, is_hair, object_key
from .viewport_meshes import frame_meshes
from .viewport_stats import object_tier, stats_lines  # noqa: F401 (viewport.object_tier, the panel's)
from .pacing import REST_SECONDS, NavigationBudget, Pacer  # noqa: F401 (viewport.REST_SECONDS)
from .viewport_display import (DEPTH_BIAS, Display, camera_frame_rect, display_of,  # noqa: F401 (viewport.*)
                               passepartout_of, region_view)

POLL_SECONDS = 0.05          # how often a building background frame is asked whether it is whole
DEFAULT_NAVIGATION_BUDGET_MS = 33.3   # until the scene's navigation_budget_ms is read
OFFSCREEN_ENV = "HAIR_PREVIEW_OFFSCREEN"
DEFAULT_SUN = ((0.3, 0.6, -1.0), (1.0, 0.98, 0.95), 2.5)   # direction, colour, strength: a scene without lights


class PreviewUnavailable(RuntimeError):
    """Why nothing can draw (said in one line in the status)."""


def _render_api():
    """The renderer package, imported on first use."""
    try:
        import moderngl  # noqa: F401 - the renderer's GL binding; its absence is the message
        from .. import render
    except ImportError as exc:
        raise PreviewUnavailable(f"moderngl is not installed ({exc}): the preview is off") from None
    return render


def frame_settings(scene, navigating: bool, **stage):
    """The frame's Settings (navigating: the navigation mode's; ``stage``: settings_map's
    share_scale or full_strands). settings_map imports the renderer's settings, so it comes
    after _render_api has said whether moderngl is there."""
    from . import settings_map
    return settings_map.frame_settings(scene, navigating=navigating, **stage)


def object_look(obj):
    """The object's ObjectLook from its Hair Preview settings."""
    from . import settings_map
    return settings_map.object_look(obj)


# ---- what a frame draws ----------------------------------------------------------------------

def _preview_on(settings) -> bool:
    return bool(getattr(settings, "enabled", True))


def visible_hair_objects(scene, view_layer, space=None) -> list:
    """The scene's hair objects this viewport shows with their preview on: in the view layer
    (collections excluded there are left out), object and collection visibility, hide in
    viewport, local view (``space``), the viewport's object type filter, and for particle hair
    a particle system shown in the viewport."""
    show_curves = getattr(space, "show_object_viewport_curves", True) if space is not None else True
    found = []
    for obj in scene.objects:
        if not is_hair(obj) or not _preview_on(getattr(obj, "hair_preview", None)):
            continue
        if obj.type == "CURVES" and not show_curves:
            continue
        if obj.type != "CURVES" and not any(m.show_viewport for m in live_updates.hair_particle_systems(obj)):
            continue
        shown = obj.visible_get(view_layer=view_layer, viewport=space) if space is not None \
            else obj.visible_get(view_layer=view_layer)
        if shown:
            found.append(obj)
    return found


def scene_lights(scene, depsgraph, records: list) -> list:
    """The scene's lights as the renders take them; one default sun when it has none."""
    render = _render_api()
    from .scene_view import scene_lights as lights_of
    boxes = [r.bbox for r in records if r.bbox is not None]
    centre = (np.min([b[0] for b in boxes], axis=0) + np.max([b[1] for b in boxes], axis=0)) / 2.0 \
        if boxes else np.zeros(3)
    lights = lights_of(scene, depsgraph, centre)
    if not lights:
        direction, colour, strength = DEFAULT_SUN
        lights = [render.Light.sun(direction, colour, strength)]
    return lights


@dataclass
class FrameInputs:
    """What one redraw of one region needs, read from the draw handler's context."""

    scene: object
    view_layer: object
    space: object
    depsgraph: object
    view_matrix: np.ndarray
    projection: np.ndarray
    viewport: tuple          # (x, y, w, h) of the region in the bound framebuffer
    playing: bool = False
    region: int = 0          # the region's pointer: each 3D view of a window paces on its own
    passepartout: tuple = ()  # camera view: the camera frame in the region and its dimming

    @property
    def view_key(self) -> tuple:
        return self.view_matrix.tobytes(), self.projection.tobytes(), tuple(self.viewport)


def frame_inputs(context) -> Optional[FrameInputs]:
    viewport = tuple(int(v) for v in gpu.state.viewport_get())
    rv3d = context.region_data
    if rv3d is None or viewport[2] < 1 or viewport[3] < 1:
        return None
    screen = context.screen
    depsgraph = context.evaluated_depsgraph_get()
    view_matrix, projection = np.array(rv3d.view_matrix, np.float64), np.array(rv3d.window_matrix, np.float64)
    passepartout = passepartout_of(context.scene, rv3d, depsgraph, view_matrix, projection, viewport[2], viewport[3])
    return FrameInputs(context.scene, context.view_layer, context.space_data, depsgraph, view_matrix, projection,
                       viewport, bool(screen is not None and screen.is_animation_playing),
                       context.region.as_pointer(), passepartout)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 240 else text[:237] + "..."


def backend_type() -> str:
    return compat.gpu_backend()


def open_path():
    """The session's path: attached on OpenGL from Blender 4.2, else (or when attaching fails)
    offscreen. Before 4.2 the attached path would build its refined frames inside Blender's
    draw (5 s of frozen UI at 20k strands in 3.4: a second context beside it crashes 3.4), so
    there offscreen is the default too, at ~1.2x the navigation redraw; ``HAIR_PREVIEW_OFFSCREEN``
    =1 forces offscreen, =0 attached (where it can attach)."""
    _render_api()
    from .attached import AttachedPath
    from .offscreen import OffscreenPath
    forced = os.environ.get(OFFSCREEN_ENV)
    if forced == "1":
        return OffscreenPath(f"{OFFSCREEN_ENV}=1")
    backend = backend_type()
    if backend != "OPENGL":
        return OffscreenPath(f"Blender draws with {backend.title()}")
    if forced != "0" and not compat.builds_beside_opengl():
        try:
            return OffscreenPath(f"Blender {bpy.app.version_string} cannot build refined frames beside its "
                                 f"OpenGL draw; {OFFSCREEN_ENV}=0 attaches")
        except Exception as exc:  # noqa: BLE001 - attached then, refining inside Blender's draw
            egl_error = _one_line(exc)
        try:
            return AttachedPath()
        except Exception as exc:  # noqa: BLE001
            raise PreviewUnavailable(f"a standalone EGL context failed ({egl_error}) and so did attaching to "
                                     f"Blender's OpenGL ({_one_line(exc)})") from None
    try:
        return AttachedPath()
    except Exception as exc:  # noqa: BLE001 - any attach failure falls back to offscreen
        attach_error = _one_line(exc)
    try:
        return OffscreenPath(f"attaching to Blender's OpenGL failed: {attach_error}")
    except Exception as exc:  # noqa: BLE001
        raise PreviewUnavailable(f"attaching to Blender's OpenGL failed ({attach_error}) and so did a "
                                 f"standalone EGL context ({_one_line(exc)})") from None


# ---- the session -----------------------------------------------------------------------------

class Session:
    """One window's overlay: its path (one Renderer), the keys it drew, each 3D view's pacing,
    the last report and status, and the failure it remembers."""

    def __init__(self, opener=open_path):
        self.opener = opener
        self.path = None
        self.keys: set = set()
        self.pacers: dict = {}       # region -> Pacer
        self.report: Optional[dict] = None
        self.budget = NavigationBudget(DEFAULT_NAVIGATION_BUDGET_MS)
        self.status = "not drawn yet"
        self.failure: Optional[str] = None
        self.failure_for: Optional[str] = None

    def draw(self, inputs: FrameInputs) -> None:
        scene = inputs.scene
        if not _preview_on(getattr(scene, "hair_preview", None)):
            self.status = "off: Hair Preview is off in this scene"
            self.report = None
            return
        self._forget_gone()
        try:
            render = _render_api()
            full = frame_settings(scene, navigating=False)
        except (PreviewUnavailable, HairError) as exc:
            self.status = f"off: {_one_line(exc)}"
            return
        signature = repr(full)
        if self.failure is not None and self.failure_for == signature:
            return
        self.failure = None
        hair, records, skipped = self._hair(inputs, render)
        if not hair:
            self.status = "nothing to draw: " + (skipped[0] if skipped else
                                                 "no visible hair object has its preview on")
            self.report = None
            return
        now = time.monotonic()
        tokens = tuple((h.key, h.token) for h in hair)
        pacer = self.pacers.setdefault(inputs.region, Pacer())
        navigating = pacer.navigating(inputs.view_key, tokens, inputs.playing, TRACKER.changed_at, now)
        stage = "navigation" if navigating else pacer.settled_stage(TRACKER.changed_at)
        self.budget.budget_ms = max(float(scene.hair_preview.navigation_budget_ms), 1.0)
        try:
            settings = self._stage_settings(scene, stage, full)
            view, bias = region_view(render, inputs.view_matrix, inputs.projection, inputs.viewport[2],
                                     inputs.viewport[3])
            lights = scene_lights(scene, inputs.depsgraph, records)
            display = replace(display_of(scene), depth_bias=bias, passepartout=inputs.passepartout)
            meshes = frame_meshes(inputs, records)
            key = (inputs.view_key, tokens, tuple(h.look for h in hair), repr(settings), repr(lights), display,
                   tuple((m.key, m.version) for m in meshes))
            if self.path is None:
                self.path = self.opener()
            start = time.perf_counter()
            report = self.path.draw(hair, view, lights, settings, display, key, inputs.viewport, inputs.region,
                                    meshes, **({"background": True} if stage != "navigation" else {}))
            draw_ms = (time.perf_counter() - start) * 1000.0
        except Exception as exc:  # noqa: BLE001 - remembered, said once, not retried per redraw
            self._fail(exc, signature)
            return
        self.keys.update(h.key for h in hair)
        if report.get("refining"):
            self._refining(stage, pacer, report, draw_ms, display.note)
            return
        quality = self._after_stage(stage, pacer, report, draw_ms, settings)
        self.report = dict(report, path=self.path.name, quality=quality, draw_ms=round(draw_ms, 3),
                           colour=display.note, skipped=skipped)
        self.status = (f"{self.path.describe()} · tier {report['tier']} · {quality}, {report['mode']} · "
                       f"colour: {display.note}" + (f" · skipped: {skipped[0]}" if skipped else ""))
        if navigating:
            _schedule_settle(pacer.rest)
        elif pacer.owes_final:
            _schedule_settle(0.0)

    def _refining(self, stage: str, pacer: Pacer, report: dict, draw_ms: float, colour: str) -> None:
        """The stage's frame builds in the background (offscreen.py): the kept frame shows, the
        stage holds until it is whole, and a timer redraws then."""
        if stage == "refine":
            pacer.refined_for = None
        label = "refined" if stage == "refine" else "full quality"
        self.report = dict(report, path=self.path.name, quality=f"building the {label} frame",
                           draw_ms=round(draw_ms, 3), colour=colour)
        self.status = f"{self.path.describe()} · building the {label} frame (the last one shows meanwhile)"
        _schedule_poll()

    def _stage_settings(self, scene, stage: str, full):
        if stage == "navigation":
            return frame_settings(scene, navigating=True, share_scale=self.budget.scale())
        return full if stage == "refine" else frame_settings(scene, navigating=False, full_strands=True)

    def _after_stage(self, stage: str, pacer: Pacer, report: dict, draw_ms: float, settings) -> str:
        """The frame's quality label; measures the navigation budget, and says whether a
        full-strand frame is still owed after a refined one."""
        if stage == "navigation":
            if not report.get("composited_again"):
                self.budget.note(draw_ms, report.get("drawn_segments", 0), settings.lod_share_scale)
            return "navigation"
        thinned = any(o.get("tier") == "thinned" for o in report["objects"])
        pacer.owes_final = stage == "refine" and thinned
        return "refined (calibrated share)" if pacer.owes_final else "full quality"

    def _hair(self, inputs: FrameInputs, render) -> tuple:
        hair, records, skipped = [], [], []
        for obj in visible_hair_objects(inputs.scene, inputs.view_layer, inputs.space):
            record = TRACKER.strands(obj, inputs.depsgraph, convert_now=False)
            if record.error is not None:
                skipped.append(record.error)
                continue
            if record.strands is None:
                continue
            try:
                look = object_look(obj)
            except HairError as exc:
                skipped.append(_one_line(exc))
                continue
            extra = {} if look is None else {"look": look}
            hair.append(render.HairObject(object_key(obj), record.strands, record.version, record.positions_version,
                                          **extra))
            records.append(record)
        live_updates.request_pending_conversion()
        return hair, records, skipped

    def _forget_gone(self) -> None:
        gone = self.keys - TRACKER.records.keys()
        if gone and self.path is not None:
            for key in gone:
                self.path.forget(key)
        self.keys -= gone

    def _fail(self, exc: BaseException, signature: str) -> None:
        where = "opening the preview" if self.path is None else f"the {self.path.name} path"
        self.failure = f"{where} failed: {_one_line(exc)}"
        self.failure_for = signature
        self.status = f"off: {self.failure} (retried when the settings change or a file loads)"
        self.report = None
        print(f"Hair Preview: {self.failure}", file=sys.stderr)
        self.release()

    def release(self, gl: bool = True) -> None:
        """Release the path (``gl=False``: the window and its GL context are gone)."""
        if self.path is not None:
            self.path.release(gl)
        self.path = None
        self.keys.clear()


# ---- the handler and its module state --------------------------------------------------------

_SESSIONS: dict = {}         # window pointer -> Session
_LATEST = {"session": None}
_HANDLE = None


def session_for(window, opener=open_path) -> Session:
    key = window.as_pointer() if window is not None else 0
    session = _SESSIONS.get(key)
    if session is None:
        session = _SESSIONS[key] = Session(opener)
    return session


def _release_closed_windows(wm) -> None:
    alive = {w.as_pointer() for w in wm.windows}
    for key in [k for k in _SESSIONS if k and k not in alive]:
        _SESSIONS.pop(key).release(gl=False)


def draw_overlay(context) -> None:
    """The POST_VIEW handler's work for one region redraw; never raises."""
    try:
        inputs = frame_inputs(context)
        if inputs is None:
            return
        _release_closed_windows(context.window_manager)
        session = session_for(context.window)
        _LATEST["session"] = session
        session.draw(inputs)
    except Exception as exc:  # noqa: BLE001 - a bug must not raise on every redraw
        session = _LATEST["session"]
        message = f"the overlay failed: {_one_line(exc)}"
        if session is not None and session.failure != message:
            session.failure, session.failure_for = message, "unexpected"
            session.status = f"off: {message}"
            print(f"Hair Preview: {message}", file=sys.stderr)


def _draw_handler():
    draw_overlay(bpy.context)


def _settle():
    """After the last move: redraw at full quality once every session has rested."""
    now = time.monotonic()
    waits = [p.remaining(now, TRACKER.changed_at) if p.owes_full else 0.0
             for s in _SESSIONS.values() for p in s.pacers.values() if p.owes_full or p.owes_final]
    if not waits:
        return None
    wait = max(waits)
    if wait > 0.0:
        return wait
    live_updates.redraw_3d_views()
    return None


def _poll():
    """While a background frame builds: redraw once one is whole (the UI never waits for it)."""
    paths = [s.path for s in _SESSIONS.values() if getattr(s.path, "refining", lambda: False)()]
    if any(p.refined() for p in paths):
        live_updates.redraw_3d_views()
    return POLL_SECONDS if paths else None


def _schedule_poll() -> None:
    if not bpy.app.timers.is_registered(_poll):
        bpy.app.timers.register(_poll, first_interval=POLL_SECONDS)


def _schedule_settle(seconds: float) -> None:
    if not bpy.app.timers.is_registered(_settle):
        bpy.app.timers.register(_settle, first_interval=seconds)


def drop_kept_frames() -> None:
    """The next redraw of every view renders, even when nothing changed (a redraw benchmark of
    the full mode; a host whose image changed under a kept frame)."""
    for session in _SESSIONS.values():
        if session.path is not None:
            session.path.drop_kept_frames()


def release_all() -> None:
    """Release every session (file load, add-on disable)."""
    for session in _SESSIONS.values():
        session.release()
    _SESSIONS.clear()
    _LATEST["session"] = None


@persistent
def _release_on_load(*_args):
    release_all()


# ---- what the panel and the tests read -------------------------------------------------------

def _session_of(context) -> Optional[Session]:
    window = getattr(context, "window", None) if context is not None else None
    if window is not None and window.as_pointer() in _SESSIONS:
        return _SESSIONS[window.as_pointer()]
    return _LATEST["session"]


def status(context=None) -> str:
    """One line: the path, tier, quality and colour transform of the last frame, or why
    nothing draws."""
    if _HANDLE is None:
        return "off: the overlay is not registered"
    session = _session_of(context)
    return session.status if session is not None else "not drawn yet: no 3D view has redrawn"


def last_report(context=None) -> Optional[dict]:
    """The last frame's report (the renderer's, plus path, quality, draw_ms, colour, skipped)."""
    session = _session_of(context)
    return session.report if session is not None else None


def draw_status(layout, context) -> None:
    text = status(context)
    layout.label(text=text, icon="ERROR" if text.startswith("off:") else "INFO")


def draw_stats(layout, context) -> None:
    column = layout.column(align=True)
    for line in stats_lines(last_report(context)):
        column.label(text=line)


def register():
    global _HANDLE
    if _HANDLE is None:
        _HANDLE = bpy.types.SpaceView3D.draw_handler_add(_draw_handler, (), "WINDOW", "POST_VIEW")
    if _release_on_load not in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.append(_release_on_load)


def unregister():
    global _HANDLE
    if _HANDLE is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_HANDLE, "WINDOW")
        _HANDLE = None
    while _release_on_load in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_release_on_load)
    for timer in (_settle, _poll):
        if bpy.app.timers.is_registered(timer):
            bpy.app.timers.unregister(timer)
    release_all()
