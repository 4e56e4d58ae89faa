"""Inside a real Blender window: the redraw time of the same particle hair, window and view in
four modes -- Blender's own Solid and Material Preview, and the overlay's navigation and full
modes over Solid -- at each strand count, near (the hair fills the view) and far (small on
screen: the volume LoD where auto picks it). The hair is 0.2 mm thick (the renderer's default
diameter: strands at its 1 px minimum, as Blender's own lines). Blender keeps drawing particle
hair under the overlay (hiding it, display method None, also empties what the add-on reads), so
the overlay's own draw time (its report's draw_ms) is kept beside each window figure.
Writes OUT/result.json; tests/bench/bench_viewport.py starts it and prints the table.

    blender --python viewport_bench.py -- --out DIR [--counts 20000,137000] [--redraws N]
            [--site PATH]...

Each figure is ``bpy.ops.wm.redraw_timer(type='DRAW_WIN')`` timed with perf_counter. Blender's
modes and the navigation mode orbit the view a little before each redraw (what navigation
is, and neither EEVEE nor the overlay may reuse a finished frame); the full mode keeps the view
still (what the overlay draws once it rests), and is timed again with the scene's meshes in the
viewport (Meshes in the Viewport: the emitter takes the hair's shadow and shadows the hair).
Temporal anti-aliasing is off throughout.
"""
import argparse
import importlib
import json
import math
import os
import sys
import time

import bpy
import mathutils


def parse(argv):
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", required=True)
    parser.add_argument("--counts", default="20000,137000")
    parser.add_argument("--redraws", type=int, default=3)
    parser.add_argument("--site", action="append", default=[])
    return parser.parse_args(argv[argv.index("--") + 1:] if "--" in argv else [])


ARGS = parse(sys.argv)
sys.path[:0] = ARGS.site
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
bpy.context.preferences.view.show_splash = False

import hair_scene  # noqa: E402

POINTS_STEP = 4            # 2**4 = 16 segments, 17 points per strand
ORBIT = math.radians(0.5)  # per redraw, alternating, so the hair stays where it was
FAR_DISTANCE = 16.0        # the curtain ~190 px across in a 1280x720 window: the volume LoD
WAIT_S = 600.0
RADIUS = 1e-4              # m


def passes(report) -> dict:
    """GPU ms of each pass the frame ran."""
    return {p["name"] + (" " + p["object"] if "object" in p else ""): p["gpu_ms"] for p in report["passes"] if p["ran"]}


class Bench(hair_scene.TimerSteps):
    def __init__(self, args):
        self.args, self.rows = args, []
        self.facts = {"rows": self.rows}
        super().__init__(args.out)

    def redraw_ms(self, orbit: bool, redraws: int = 0, afresh: bool = False) -> float:
        """Mean ms of ``redraws`` (default --redraws) DRAW_WIN redraws: one call when still, one
        per redraw after a small orbit when ``orbit``; ``afresh``: still, but the overlay renders
        each one (it would composite its kept frame again)."""
        window = bpy.context.window_manager.windows[0]
        r3d = self.space.region_3d
        redraws = redraws or self.args.redraws
        total = 0.0
        with bpy.context.temp_override(window=window, area=self.area, region=self.region):
            if not orbit and not afresh:
                start = time.perf_counter()
                bpy.ops.wm.redraw_timer(type="DRAW_WIN", iterations=redraws)
                return (time.perf_counter() - start) * 1e3 / redraws
            for i in range(redraws):
                if afresh:
                    self.viewport.drop_kept_frames()
                else:
                    turn = mathutils.Quaternion((0.0, 0.0, 1.0), ORBIT if i % 2 == 0 else -ORBIT)
                    r3d.view_rotation = turn @ r3d.view_rotation
                start = time.perf_counter()
                bpy.ops.wm.redraw_timer(type="DRAW_WIN", iterations=1)
                total += time.perf_counter() - start
        return total * 1e3 / redraws

    def settle(self, until, what: str):
        """Redraw and give the event loop time until ``until()`` holds (shader compiles, the
        overlay's particle conversion on its timer)."""
        deadline = time.monotonic() + WAIT_S
        while not until():
            if time.monotonic() > deadline:
                raise RuntimeError(f"waited {WAIT_S} s for {what}")
            self.redraw_ms(False, 1)
            yield 0.2

    def blender_mode(self, shading: str):
        self.overlay(False)
        self.space.shading.type = shading
        compiling = getattr(bpy.app, "is_job_running", lambda job: False)
        yield from self.settle(lambda: not compiling("SHADER_COMPILATION"), "shader compilation")
        self.redraw_ms(True, 1)  # one more frame of this mode before the timed ones
        return self.redraw_ms(True)

    def our_mode(self, navigating: bool, strands: int):
        self.overlay(True)
        self.space.shading.type = "SOLID"

        want = "navigation" if navigating else "full quality"

        def ready():
            report = self.viewport.last_report()
            return report is not None and report["strands"] == strands and (navigating or report["quality"] == want)
        yield from self.settle(ready, f"the overlay to draw {strands} strands at {want}")
        self.redraw_ms(navigating, 1, afresh=not navigating)
        ms = self.redraw_ms(navigating, afresh=not navigating)
        report = self.viewport.last_report()
        if report["quality"] != want or report.get("composited_again"):
            raise RuntimeError(f"measured {report['quality']} frames (composited again: "
                               f"{report.get('composited_again')}), not rendered {want}: {self.viewport.status()}")
        return ms, report

    def overlay(self, on: bool):
        bpy.context.scene.hair_preview.enabled = on

    def run(self):
        import gpu
        window = bpy.context.window_manager.windows[0]
        module = hair_scene.addon_module()
        self.viewport = importlib.import_module(module + ".addon.blender.viewport")
        self.overlay(False)
        hair_scene.clear_scene()
        self.hair = hair_scene.add_particle_hair("Hair", 1, POINTS_STEP, RADIUS)
        self.area, self.region, self.space = hair_scene.fill_window(window)
        hair_scene.plain_view(self.space, flat=False)
        yield 0.3
        self.area, self.region, self.space = hair_scene.view3d(window)
        self.facts.update(blender=bpy.app.version_string, gpu=gpu.platform.renderer_get(),
                          window=[self.region.width, self.region.height], redraws=self.args.redraws,
                          module=module)
        settings = self.hair.modifiers["hair"].particle_system.settings
        near = self.space.region_3d.view_distance
        for count in (int(c) for c in self.args.counts.split(",")):
            start = time.perf_counter()
            settings.count = count
            bpy.context.view_layer.update()
            built_s = time.perf_counter() - start
            for view, distance in (("near", near), ("far", FAR_DISTANCE)):
                self.space.region_3d.view_distance = distance
                row = dict(strands=count, points=2 ** POINTS_STEP + 1, view=view, build_s=built_s)
                row["solid_ms"] = yield from self.blender_mode("SOLID")
                row["material_ms"] = yield from self.blender_mode("MATERIAL")
                row["navigation_ms"], nav = yield from self.our_mode(True, count)
                row["full_ms"], full = yield from self.our_mode(False, count)
                row["full_again_ms"] = self.redraw_ms(False)    # nothing changed: composited again
                bpy.context.scene.hair_preview.viewport_meshes = True      # the emitter: shadowed, shadowing
                row["meshes_ms"], meshes = yield from self.our_mode(False, count)
                bpy.context.scene.hair_preview.viewport_meshes = False
                row.update(meshes_draw_ms=meshes["draw_ms"], meshes_passes=passes(meshes),
                           meshes=[m["name"] for m in meshes.get("meshes", ())])
                row.update(navigation_lod=[o["lod"] for o in nav["objects"]], navigation_mode=nav["mode"],
                           full_lod=[o["lod"] for o in full["objects"]], full_mode=full["mode"],
                           projected_px=[o["projected_px"] for o in full["objects"]],
                           navigation_draw_ms=nav["draw_ms"], full_draw_ms=full["draw_ms"],
                           path=full["path"], navigation_passes=passes(nav), full_passes=passes(full))
                self.rows.append(row)
                print("bench row:", json.dumps(row), flush=True)
            self.space.region_3d.view_distance = near


bpy.app.timers.register(Bench(ARGS).tick, first_interval=0.5)
