"""Inside a real Blender window: build hair and a cube in front of part of it, draw a known
quad (the harness's own check of the screenshots and the region crop), then turn the overlay
on and off, move the hair's points, disable the add-on, grabbing the 3D view after each step.
Writes OUT/result.json (facts, or the error), OUT/shots.npz (the region's pixels per step) and
OUT/reference.npz (what the overlay drew from: strands, look, settings, lights, view) for the
headless reference, and OUT/<step>.png (the whole screen). tests/test_real_window.py reads them;
this script asserts nothing.

    blender --python overlay_shots.py -- --out DIR [--strands N] [--points M] [--site PATH]...

``--site``: folders put on sys.path first (3.4: the dev venv's packages and its link to
this checkout). The environment's HAIR_PREVIEW_OFFSCREEN=1 forces the offscreen path, =0 the attached one.
"""
import argparse
import dataclasses
import importlib
import json
import os
import sys
import time
import traceback

import bpy
import mathutils

STEP_DELAY = 0.3   # seconds given to the event loop between steps (depsgraph, notifiers, redraw)
FULL_WAIT_S = 60.0  # the overlay's full-quality frame must come within this (software GL)
POLL_S = 0.3       # between looks at the redraw counter
MOVE = (0.25, 0.0, 0.0)


def parse(argv):
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", required=True)
    parser.add_argument("--strands", type=int, default=1200)
    parser.add_argument("--points", type=int, default=16)
    parser.add_argument("--site", action="append", default=[])
    return parser.parse_args(argv[argv.index("--") + 1:] if "--" in argv else [])


ARGS = parse(sys.argv)
sys.path[:0] = ARGS.site
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
bpy.context.preferences.view.show_splash = False  # read after --python scripts, before the splash opens

import numpy as np  # noqa: E402 (3.4: from --site)

import hair_scene  # noqa: E402
import screen  # noqa: E402


class Trivial:
    """A POST_VIEW handler filling the hair's bounding box's mid plane (y) with magenta,
    depth-tested against the scene: a known picture where the view's matrices put it."""

    COLOR = (1.0, 0.0, 1.0, 1.0)

    def __init__(self, hair):
        import gpu
        self.hair = hair
        self.shader = gpu.shader.from_builtin("UNIFORM_COLOR")

    def corners(self):
        box = np.array([self.hair.matrix_world @ mathutils.Vector(c)
                        for c in self.hair.evaluated_get(bpy.context.evaluated_depsgraph_get()).bound_box])
        lo, hi = box.min(axis=0).tolist(), box.max(axis=0).tolist()   # floats for JSON, whatever numpy's scalars
        y = (lo[1] + hi[1]) / 2
        return [(lo[0], y, lo[2]), (hi[0], y, lo[2]), (hi[0], y, hi[2]), (lo[0], y, hi[2])]

    def draw(self):
        import gpu
        from gpu_extras.batch import batch_for_shader
        batch = batch_for_shader(self.shader, "TRIS", {"pos": self.corners()}, indices=((0, 1, 2), (0, 2, 3)))
        gpu.state.depth_test_set("LESS_EQUAL")
        self.shader.bind()
        self.shader.uniform_float("color", self.COLOR)
        batch.draw(self.shader)
        gpu.state.depth_test_set("NONE")

    def on(self):
        self.handle = bpy.types.SpaceView3D.draw_handler_add(self.draw, (), "WINDOW", "POST_VIEW")

    def off(self):
        bpy.types.SpaceView3D.draw_handler_remove(self.handle, "WINDOW")


class DrawCounter:
    """Counts the 3D view's redraws (a POST_VIEW handler that draws nothing)."""

    def __init__(self):
        self.count = 0
        self.handle = bpy.types.SpaceView3D.draw_handler_add(self.draw, (), "WINDOW", "POST_VIEW")

    def draw(self):
        self.count += 1


class Overlay:
    """The add-on's overlay through its own API: the scene's switch, viewport.status() and
    last_report(), and what it drew from (the tracker's strands, settings_map's look and
    settings, viewport's lights)."""

    def __init__(self, module: str):
        self.module = module
        self.viewport = importlib.import_module(module + ".addon.blender.viewport")
        self.settings_map = importlib.import_module(module + ".addon.blender.settings_map")
        self.live = importlib.import_module(module + ".addon.blender.live_updates")

    def switch(self, on: bool):
        bpy.context.scene.hair_preview.enabled = on

    def report(self):
        return self.viewport.last_report()

    def facts(self) -> dict:
        return {"status": self.viewport.status(), "report": self.report()}

    def inputs(self, hair, view: dict) -> dict:
        """What the last full-quality frame drew from, as arrays and JSON (reference.npz)."""
        scene = bpy.context.scene
        record = self.live.TRACKER.records[self.live.object_key(hair)]
        strands = record.strands
        lights = self.viewport.scene_lights(scene, bpy.context.evaluated_depsgraph_get(), [record])
        arrays = {name: getattr(strands, name) for name in ("points", "offsets", "thickness", "color",
                                                           "transparency", "tangents")
                  if getattr(strands, name, None) is not None}
        settings = self.settings_map.frame_settings(scene, navigating=False)
        look = self.settings_map.object_look(hair)
        display = self.viewport.display_of(scene)
        meta = {"settings": dataclasses.asdict(settings), "look": dataclasses.asdict(look),
                "lights": [dataclasses.asdict(light) for light in lights], "view": view,
                "display": dataclasses.asdict(display), "key": self.live.object_key(hair),
                "curve": strands.meta.get("curve")}
        return dict(arrays, meta=np.array(json.dumps(meta, default=float)))

    def leftovers(self) -> list:
        """The add-on's functions still in Blender's handler lists, its timers still registered,
        and its draw handle if still held: what disabling it must leave empty."""
        found = [f"{name}: {fn.__module__}.{fn.__name__}" for name in dir(bpy.app.handlers)
                 if isinstance(getattr(bpy.app.handlers, name), list)
                 for fn in getattr(bpy.app.handlers, name) if getattr(fn, "__module__", "").startswith(self.module)]
        for module in (self.viewport, self.live):
            for name, fn in vars(module).items():
                if callable(fn) and getattr(fn, "__module__", None) == module.__name__ and \
                        bpy.app.timers.is_registered(fn):
                    found.append(f"timer: {module.__name__}.{name}")
        if self.viewport._HANDLE is not None:
            found.append("viewport._HANDLE still held")
        return found


class Run:
    """The steps, one per timer tick: Blender redraws between them."""

    def __init__(self, args):
        self.args, self.facts, self.shots = args, {"steps": []}, {}
        self.out = args.out
        os.makedirs(self.out, exist_ok=True)
        self.steps = self.run()

    def tick(self):
        try:
            return next(self.steps)
        except StopIteration:
            self.finish()
        except Exception:  # noqa: BLE001 - reported to the test, which fails on it
            self.facts["error"] = traceback.format_exc()
            print(self.facts["error"], file=sys.stderr)
            self.finish()
        return None

    def shot(self, name: str, **facts) -> None:
        whole = screen.grab()
        screen.write_png(os.path.join(self.out, f"{name}.png"), whole)
        self.shots[name] = hair_scene.region_crop(whole, self.window, self.region)
        self.facts["steps"].append(dict(name=name, **facts))

    def full_frame(self, overlay):
        """Redraw until the overlay's last frame is a full-quality one (it draws navigation
        frames while things move, then redraws once they rest)."""
        deadline = time.monotonic() + FULL_WAIT_S
        while True:
            hair_scene.redraw(1)
            report = overlay.report()
            if report is not None and report.get("quality") == "full quality":
                return
            if time.monotonic() > deadline:
                raise RuntimeError(f"no full-quality overlay frame in {FULL_WAIT_S} s: {overlay.facts()}")
            yield STEP_DELAY

    def run(self):
        import addon_utils
        import gpu
        self.window = bpy.context.window_manager.windows[0]
        self.facts.update(blender=bpy.app.version_string, gpu=gpu.platform.renderer_get(),
                          backend=gpu.platform.backend_type_get() if hasattr(gpu.platform, "backend_type_get")
                          else "OPENGL", path_forced=os.environ.get("HAIR_PREVIEW_OFFSCREEN"))
        module = self.facts["module"] = hair_scene.addon_module()
        overlay = Overlay(module)
        overlay.switch(False)
        scene = bpy.context.scene
        scene.view_settings.view_transform = "Standard"  # what the overlay encodes exactly
        hair_scene.clear_scene()
        start = time.perf_counter()
        hair = hair_scene.add_curves_hair("Hair", self.args.strands, self.args.points)
        self.facts.update(build_s=time.perf_counter() - start, strands=len(hair.data.curves),
                          points=len(hair.data.points))
        hair_scene.hide_native(hair)
        cube = hair_scene.add_cube()
        self.facts["cube_color"] = list(cube.color)
        hair_scene.fill_window(self.window)
        hair_scene.plain_view(hair_scene.view3d(self.window)[2])
        yield STEP_DELAY
        _area, self.region, space = hair_scene.view3d(self.window)
        self.facts["region"] = [self.region.x, self.region.y, self.region.width, self.region.height]
        view = self.facts["view"] = hair_scene.view_of(self.region, space)

        counter = DrawCounter()
        quad = Trivial(hair)
        quad.on()
        hair_scene.redraw()
        self.shot("quad", corners=quad.corners())
        quad.off()
        hair_scene.redraw()
        self.shot("off")

        overlay.switch(True)
        yield from self.full_frame(overlay)
        self.shot("on", **overlay.facts())
        np.savez_compressed(os.path.join(self.out, "reference.npz"), **overlay.inputs(hair, view))
        overlay.switch(False)
        hair_scene.redraw()
        self.shot("off_after", **overlay.facts())

        overlay.switch(True)
        scene.hair_preview.navigation_mode = False  # one redraw after the move, no settling one after it
        yield from self.full_frame(overlay)
        hair_scene.move_points(hair, MOVE)
        hair_scene.view3d(self.window)[0].tag_redraw()  # as an operator would: 3.4 does not redraw for this edit
        self.facts["move"] = MOVE
        drawn, moved_at = counter.count, time.monotonic()
        while counter.count == drawn:  # the event loop evaluates the depsgraph, then redraws
            if time.monotonic() - moved_at > FULL_WAIT_S:
                raise RuntimeError(f"the moved points brought no redraw in {FULL_WAIT_S} s")
            yield POLL_S
        self.shot("moved", redraws=counter.count - drawn, **overlay.facts())
        overlay.switch(False)
        hair_scene.redraw()
        self.shot("moved_off")

        overlay.switch(True)
        yield from self.full_frame(overlay)
        addon_utils.disable(module, default_set=True)
        hair_scene.redraw()
        self.shot("disabled", leftovers=overlay.leftovers(), status=overlay.viewport.status())

    def finish(self):
        np.savez_compressed(os.path.join(self.out, "shots.npz"), **self.shots)
        with open(os.path.join(self.out, "result.json"), "w") as handle:
            json.dump(self.facts, handle, indent=1, default=str)
        sys.stdout.flush()
        os._exit(0)  # no quit.blend, no GPU teardown (slow on lavapipe); every file is written


bpy.app.timers.register(Run(ARGS).tick, first_interval=0.5)
