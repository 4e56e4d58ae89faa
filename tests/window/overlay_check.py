"""The viewport overlay in a real window, run inside Blender (4.3.2 OpenGL or Vulkan; any Blender
with Curves.add_curves):

    blender --gpu-backend opengl|vulkan FILE.blend --python tests/window/overlay_check.py \
        -- --out DIR [--expect-path attached|offscreen]

with the extension installed and enabled for that Blender's user (FILE.blend: any file, so no
splash screen covers the view). A small groom (scalp_groom → Curves) and a red cube in front
of part of it fill a 3D view; each check redraws the window (``wm.redraw_timer`` on the 3D view
area) and grabs the X screen (``xwd -root``, tests/window/screen.py). Checks:

- hair-coloured pixels with the overlay on, none with it off (``scene.hair_preview.enabled``);
- none where the cube hides the hair, and some there once the cube is hidden;
- the path the backend should take (``--expect-path``) and the rested frame at full quality;
- the GL state unchanged around the handler's draw (OpenGL, attached path);
- moved points: versions (v, p) -> (v, p + 1), a navigation frame saying "positions updated",
  then full quality, and a different image;
- a moving view draws navigation frames and the settle timer a full-quality one;
- legacy particle hair converted once (in a timer) and drawn; orthographic and camera views;
- a file load releases the sessions and records; disabling the add-on removes its handlers.

Writes DIR/results.json (``ok``, ``failures``, ``status``, ``path``, counts, timings in ms:
Blender's whole redraw and the overlay's own share per frame kind) and the screenshots as
PNGs, then quits."""
import argparse
import json
import os
import sys
import time
import traceback

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import hair_scene  # noqa: E402 - tests/window/hair_scene.py: the scene the window tests build
import screen  # noqa: E402 - tests/window/screen.py: xwd -root as numpy, PNG writer


def addon_package():
    """The installed add-on's package: the extension (4.2+) or the legacy add-on."""
    for name in ("bl_ext.user_default.hair_preview", "hair_preview"):
        try:
            return __import__(name, fromlist=["addon"])
        except ImportError:
            continue
    raise RuntimeError("the hair_preview add-on is not installed for this Blender's user")


def arguments():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    parser = argparse.ArgumentParser(prog="overlay_check.py")
    parser.add_argument("--out", required=True)
    parser.add_argument("--strands", type=int, default=3000)
    parser.add_argument("--points", type=int, default=12)
    parser.add_argument("--expect-path", choices=("attached", "offscreen"))
    parser.add_argument("--timing-redraws", type=int, default=3)
    return parser.parse_args(argv)


def hair_pixels(rgb: np.ndarray) -> np.ndarray:
    """Brown hair (r > g > b, clearly): Blender's greys and the red cube are neither."""
    r, g, b = (rgb[..., i].astype(np.int32) for i in range(3))
    return (r > g + 8) & (g > b + 8) & (g > 20)


class Check:
    def __init__(self, args):
        self.args = args
        self.out = args.out
        os.makedirs(self.out, exist_ok=True)
        self.package = addon_package()
        from importlib import import_module
        base = self.package.__name__
        self.viewport = import_module(base + ".addon.blender.viewport")
        self.attached = import_module(base + ".addon.blender.attached")
        self.gl_state = import_module(base + ".addon.gpu.gl_state")
        self.groom = import_module(base + ".addon.groom")
        self.hair_io = import_module(base + ".addon.blender.hair_io")
        self.results = {"blender": bpy.app.version_string, "failures": [], "timings_ms": {}, "counts": {}}
        self.frames = []            # (quality, gpu states) of every frame the overlay drew
        self.draws = []             # (quality, the overlay's own ms, whether offscreen reused the last)
        draw = self.viewport.Session.draw

        def recording(session, inputs):
            draw(session, inputs)
            report = session.report or {}
            self.frames.append((report.get("quality"), [o["gpu_state"] for o in report.get("objects", ())]))
            if report:
                self.draws.append((report["quality"], report["draw_ms"], bool(report.get("composited_again"))))
        self.viewport.Session.draw = recording

    # -- helpers ---------------------------------------------------------------------------
    def expect(self, condition: bool, message: str) -> None:
        if not condition:
            self.results["failures"].append(message)
            print("FAIL:", message, flush=True)

    def view3d(self):
        window = bpy.context.window_manager.windows[0]
        area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
        region = next(r for r in area.regions if r.type == "WINDOW")
        return window, area, region, area.spaces.active

    def redraw(self, iterations: int = 1) -> float:
        """Redraw the window ``iterations`` times; ms per redraw."""
        window, area, region, _space = self.view3d()
        with bpy.context.temp_override(window=window, area=area, region=region):
            start = time.perf_counter()
            bpy.ops.wm.redraw_timer(type="DRAW_WIN", iterations=iterations)
        return (time.perf_counter() - start) * 1000.0 / iterations

    def grab(self, name: str) -> np.ndarray:
        """The 3D view region's pixels, saved as DIR/name.png; row 0 at the top."""
        window, _area, region, _space = self.view3d()
        shot = screen.grab()
        top = shot.shape[0] - (window.y + region.y + region.height)
        crop = shot[top:top + region.height, window.x + region.x:window.x + region.x + region.width]
        screen.write_png(os.path.join(self.out, name + ".png"), crop)
        return crop

    def cube_rect(self, margin: int = 4) -> tuple:
        """The cube's screen rect in the region crop (row 0 at the top), shrunk by ``margin``."""
        _window, _area, region, space = self.view3d()
        cube = bpy.data.objects["Occluder"]
        corners = np.array([cube.matrix_world @ v.co for v in cube.data.vertices])
        m = np.array(space.region_3d.perspective_matrix)
        clip = np.c_[corners, np.ones(len(corners))] @ m.T
        ndc = clip[:, :2] / clip[:, 3:4]
        x = (ndc[:, 0] + 1.0) / 2.0 * region.width
        y = (1.0 - (ndc[:, 1] + 1.0) / 2.0) * region.height
        return (int(x.min()) + margin, int(y.min()) + margin, int(x.max()) - margin, int(y.max()) - margin)

    def wait_for(self, predicate, timeout: float):
        """Yield to Blender's event loop until ``predicate()`` or ``timeout`` seconds."""
        end = time.monotonic() + timeout
        while not predicate() and time.monotonic() < end:
            yield 0.2

    def report(self) -> dict:
        return self.viewport.last_report() or {}

    # -- the scene -------------------------------------------------------------------------
    def build(self) -> None:
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        strands = self.groom.scalp_groom(self.args.strands, self.args.points, "wavy", 1)
        self.hair = self.hair_io.add_curves_object(strands, "Hair")
        self.hair.color = (0.5, 0.5, 0.5, 1.0)
        bpy.ops.mesh.primitive_cube_add(size=0.06, location=(0.045, -0.5, -0.02))
        cube = bpy.context.view_layer.objects.active
        cube.name = "Occluder"
        cube.color = (1.0, 0.0, 0.0, 1.0)
        for obj in bpy.context.view_layer.objects:
            obj.select_set(False)
        scene = bpy.context.scene
        scene.view_settings.view_transform = "Standard"
        _window, _area, _region, space = self.view3d()
        shading = space.shading
        shading.type, shading.light, shading.color_type = "SOLID", "FLAT", "OBJECT"
        shading.show_object_outline = shading.show_cavity = shading.show_shadows = False
        overlay = space.overlay
        for flag in ("show_floor", "show_axis_x", "show_axis_y", "show_axis_z", "show_cursor", "show_text",
                     "show_extras", "show_outline_selected", "show_object_origins", "show_stats"):
            if hasattr(overlay, flag):
                setattr(overlay, flag, False)
        space.show_gizmo = False
        for region in ("toolbar", "header", "tool_header", "ui"):
            setattr(space, f"show_region_{region}", False)
        space.lens, space.clip_start, space.clip_end = 50.0, 0.01, 100.0
        r3d = space.region_3d
        r3d.view_perspective = "PERSP"
        r3d.view_location = (0.0, 0.0, -0.05)
        r3d.view_rotation = (np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0)   # front: looking along +Y
        r3d.view_distance = 0.9

    # -- the checks, one step per timer call ------------------------------------------------
    def steps(self):
        results, counts, timings = self.results, self.results["counts"], self.results["timings_ms"]
        self.build()
        yield 1.0
        self.redraw()
        yield 0.6                      # the settle timer's full-quality frame
        timings["first_full_frame"] = self.redraw()
        report = self.report()
        results["status"] = self.viewport.status()
        results["path"] = report.get("path")
        results["quality"] = report.get("quality")
        results["report_draw_ms"] = report.get("draw_ms")
        results["passes"] = {p["name"]: p["gpu_ms"] for p in report.get("passes", ()) if p["ran"]}
        print("STATUS:", results["status"], flush=True)
        if self.args.expect_path:
            self.expect(results["path"] == self.args.expect_path,
                        f"path {results['path']!r}, expected {self.args.expect_path!r} ({results['status']})")
        self.expect(report.get("quality") == "full quality", f"rested frame is {report.get('quality')!r}")
        timings["full_redraw"] = self.redraw(self.args.timing_redraws)
        on = self.grab("overlay_on")
        counts["hair_on"] = int(hair_pixels(on).sum())
        self.expect(counts["hair_on"] > 500, f"only {counts['hair_on']} hair pixels with the overlay on")

        x0, y0, x1, y1 = rect = self.cube_rect()
        results["cube_rect"] = rect
        counts["hair_in_cube_rect"] = int(hair_pixels(on[y0:y1, x0:x1]).sum())
        cube_red = on[y0:y1, x0:x1]
        counts["red_in_cube_rect"] = int(((cube_red[..., 0] > 200) & (cube_red[..., 1] < 60)).sum())
        self.expect(counts["hair_in_cube_rect"] == 0, f"{counts['hair_in_cube_rect']} hair pixels over the cube")
        bpy.data.objects["Occluder"].hide_set(True)
        yield 0.6
        self.redraw()
        hidden = self.grab("cube_hidden")
        counts["hair_in_rect_cube_hidden"] = int(hair_pixels(hidden[y0:y1, x0:x1]).sum())
        self.expect(counts["hair_in_rect_cube_hidden"] > 50,
                    f"only {counts['hair_in_rect_cube_hidden']} hair pixels behind the hidden cube: the test "
                    "does not show occlusion")
        bpy.data.objects["Occluder"].hide_set(False)

        if self.viewport.backend_type() == "OPENGL" and results["path"] == "attached":
            yield from self.gl_state_check()

        tracker = self.viewport.TRACKER.records[self.hair.name_full]
        versions = tracker.version, tracker.positions_version
        drawn = len(self.frames)
        hair_scene.move_points(self.hair, (0.03, 0.0, 0.02))
        yield 0.05
        timings["positions_changed_redraw"] = self.redraw()
        yield from self.wait_for(lambda: self.frames[-1][0] == "full quality", 20.0)
        after = self.frames[drawn:]
        results["frames_after_move"] = after
        self.expect((tracker.version, tracker.positions_version) == (versions[0], versions[1] + 1),
                    f"moving points took the versions from {versions} to "
                    f"{(tracker.version, tracker.positions_version)}")
        self.expect(bool(after) and after[0] == ("navigation", ["positions updated"]),
                    f"the first frame after moving points was {after[:1]}")
        self.expect(bool(after) and after[-1][0] == "full quality", f"frames after the move: {after}")
        self.redraw()
        moved = self.grab("points_moved")
        changed = hair_pixels(moved) != hair_pixels(on)
        counts["pixels_changed_by_move"] = int(changed.sum())
        self.expect(counts["pixels_changed_by_move"] > 200, "moving the points did not change the image")

        space = self.view3d()[3]
        nav = []
        for step in range(self.args.timing_redraws):
            space.region_3d.view_distance = 0.9 + 0.01 * (step + 1)
            nav.append(self.redraw())
        timings["navigation_redraw"] = float(np.mean(nav))
        self.expect(self.report().get("quality") == "navigation", "a moving view did not draw in navigation mode")
        drawn = len(self.frames)
        start = time.monotonic()
        yield from self.wait_for(lambda: any(q == "full quality" for q, _ in self.frames[drawn:]), 20.0)
        results["settle_redraw_after_s"] = round(time.monotonic() - start, 2)
        self.expect(any(q == "full quality" for q, _ in self.frames[drawn:]),
                    f"no full-quality frame after the view rested: {self.frames[drawn:]} (no settle redraw)")
        results["settled_report"] = {k: self.report().get(k) for k in ("quality", "mode", "draw_ms")}

        self.hair.display_type = "BOUNDS"      # Blender's own strands out of the way: the preview alone
        yield 0.7
        self.redraw()
        counts["hair_preview_only"] = int(hair_pixels(self.grab("preview_only")).sum())
        self.hair.display_type = "TEXTURED"

        yield from self.particle_check()
        yield from self.other_views_check()

        bpy.context.scene.hair_preview.enabled = False
        yield 0.3
        timings["overlay_off_redraw"] = self.redraw(self.args.timing_redraws)
        off = self.grab("overlay_off")
        counts["hair_off"] = int(hair_pixels(off).sum())
        self.expect(counts["hair_off"] == 0, f"{counts['hair_off']} hair pixels with the overlay off")
        results["status_off"] = self.viewport.status()
        bpy.context.scene.hair_preview.enabled = True
        yield from self.release_check()

    def other_views_check(self):
        """An orthographic view and a camera view: the hair draws from their projections and
        the cube still hides it."""
        counts = self.results["counts"]
        r3d = self.view3d()[3].region_3d
        r3d.view_perspective = "ORTHO"
        yield 0.7
        self.redraw()
        for name in ("ortho", "camera"):
            if name == "camera":
                data = bpy.data.cameras.new("Camera")
                data.lens = 85.0
                camera = bpy.data.objects.new("Camera", data)
                bpy.context.scene.collection.objects.link(camera)
                camera.location, camera.rotation_euler = (0.0, -1.2, -0.05), (1.5708, 0.0, 0.0)
                bpy.context.scene.camera = camera
                r3d.view_perspective = "CAMERA"
                yield 0.7
                self.redraw()
            self.results[f"{name}_objects"] = [(o["lod"], o["projected_px"]) for o in self.report().get("objects", ())]
            shot = self.grab(name + "_view")
            x0, y0, x1, y1 = self.cube_rect(margin=6)
            counts[f"hair_{name}"] = int(hair_pixels(shot).sum())
            counts[f"hair_over_cube_{name}"] = int(hair_pixels(shot[y0:y1, x0:x1]).sum())
            self.expect(counts[f"hair_{name}"] > 10000 and counts[f"hair_over_cube_{name}"] == 0,
                        f"{name} view: {counts[f'hair_{name}']} hair pixels, {counts[f'hair_over_cube_{name}']} "
                        "over the cube")
        r3d.view_perspective = "PERSP"

    def particle_check(self):
        """Legacy particle hair converts in a timer (an operator cannot run while Blender draws),
        once per change: no conversion loop while nothing changes."""
        counts = self.results["counts"]
        left = slice(0, self.view3d()[2].width // 3)      # where the fur grows, left of the groom
        before = int(hair_pixels(self.grab("before_particles")[:, left]).sum())
        bpy.ops.mesh.primitive_plane_add(size=0.12, location=(-0.32, -0.1, 0.05), rotation=(1.5708, 0.0, 0.0))
        emitter = bpy.context.view_layer.objects.active
        emitter.name = "Fur"
        modifier = emitter.modifiers.new("fur", "PARTICLE_SYSTEM")
        settings = modifier.particle_system.settings
        settings.type, settings.count, settings.hair_length = "HAIR", 300, 0.08
        for _ in range(3):
            yield 0.5
            self.redraw()
        record = self.viewport.TRACKER.records.get(emitter.name_full)
        counts["particle_conversions"] = None if record is None else record.conversions
        yield 1.0
        self.redraw()
        yield 1.0
        self.redraw()
        counts["particle_conversions_later"] = None if record is None else record.conversions
        counts["fur_pixels_before"] = before
        counts["fur_pixels"] = int(hair_pixels(self.grab("particles")[:, left]).sum())
        self.expect(record is not None and record.strands is not None and record.strands.strand_count == 300,
                    f"the particle hair was not converted ({None if record is None else record.error})")
        self.expect(counts["particle_conversions"] == counts["particle_conversions_later"],
                    f"particle hair converted again while nothing changed: {counts['particle_conversions']} -> "
                    f"{counts['particle_conversions_later']}")
        self.expect(counts["fur_pixels"] > before + 100, "the particle hair draws no hair pixels")
        bpy.data.objects.remove(emitter)

    def release_check(self):
        """A file load releases the sessions (the attached path's GL objects with Blender's
        context current) and the records; disabling the add-on removes every handler."""
        yield 0.6
        self.redraw()
        session = self.viewport._LATEST["session"]
        path = session.path
        seen = {}

        @bpy.app.handlers.persistent
        def look(*_args):
            seen["window_context_current"] = getattr(path, "gl_context", None) == \
                self.attached.CurrentContext.capture()
        bpy.app.handlers.load_pre.append(look)
        bpy.ops.wm.read_homefile(use_empty=True)
        bpy.app.handlers.load_pre.remove(look)
        self.results["window_context_current_at_load_pre"] = seen.get("window_context_current")
        self.expect(self.viewport._SESSIONS == {} and not self.viewport.TRACKER.records, "a file load kept state")
        thread = getattr(path, "thread", None)
        self.expect(getattr(path, "renderer", None) is None and (thread is None or not thread._thread.is_alive()),
                    "a file load did not release the session's path")
        yield 0.3
        import addon_utils
        addon_utils.disable(self.package.__name__)
        ours = [h for name in ("depsgraph_update_post", "frame_change_post", "undo_post", "redo_post", "load_pre")
                for h in getattr(bpy.app.handlers, name) if getattr(h, "__module__", "").startswith(self.package.__name__)]
        self.results["handlers_after_disable"] = [h.__name__ for h in ours]
        self.expect(not ours and self.viewport._HANDLE is None, f"disabling left handlers: {ours}")
        self.redraw()
        addon_utils.enable(self.package.__name__)

    def gl_state_check(self):
        """Our handler replaced by one that captures the GL state around its draw."""
        viewport, gl_state = self.viewport, self.gl_state
        differences = []

        def wrapped():
            before = gl_state.capture()
            viewport.draw_overlay(bpy.context)
            differences.append(gl_state.differences(before, gl_state.capture()))
        bpy.types.SpaceView3D.draw_handler_remove(viewport._HANDLE, "WINDOW")
        handle = bpy.types.SpaceView3D.draw_handler_add(wrapped, (), "WINDOW", "POST_VIEW")
        try:
            self.bpy_view_nudge()
            self.redraw()           # navigation frame
            yield 0.6
            self.redraw()           # full-quality frame
        finally:
            bpy.types.SpaceView3D.draw_handler_remove(handle, "WINDOW")
            viewport._HANDLE = bpy.types.SpaceView3D.draw_handler_add(viewport._draw_handler, (), "WINDOW",
                                                                      "POST_VIEW")
        self.results["gl_state_draws"] = len(differences)
        self.results["gl_state_differences"] = [d for d in differences if d]
        self.expect(len(differences) >= 2, f"the wrapped handler drew {len(differences)} times")
        self.expect(not any(differences), f"GL state changed: {[d for d in differences if d][:1]}")

    def bpy_view_nudge(self):
        space = self.view3d()[3]
        space.region_3d.view_distance += 0.001

    def run(self):
        generator = self.steps()

        def tick():
            try:
                return next(generator)
            except StopIteration:
                self.finish()
            except Exception:  # noqa: BLE001 - recorded, then quit
                self.results["failures"].append("the check raised:\n" + traceback.format_exc())
                print(traceback.format_exc(), flush=True)
                self.finish()
            return None
        bpy.app.timers.register(tick, first_interval=0.5, persistent=True)   # the check loads a file

    def finish(self):
        for quality in ("full quality", "navigation"):
            rendered = [ms for q, ms, reused in self.draws if q == quality and not reused]
            self.results["timings_ms"][f"overlay_{quality.split()[0]}_frames"] = \
                {"count": len(rendered), "median": float(np.median(rendered)) if rendered else None}
        reused = [ms for _q, ms, again in self.draws if again]
        self.results["timings_ms"]["overlay_reused_frames"] = \
            {"count": len(reused), "median": float(np.median(reused)) if reused else None}
        self.results["ok"] = not self.results["failures"]
        with open(os.path.join(self.out, "results.json"), "w") as handle:
            json.dump(self.results, handle, indent=2, default=str)
        print("RESULTS:", json.dumps(self.results, default=str), flush=True)
        bpy.ops.wm.quit_blender()


Check(arguments()).run()
