"""Inside a real Blender window: how long Blender's UI thread stops while the overlay refines.
Particle hair (--count strands × 17 points, 0.2 mm) fills the view; the view is orbited a
little (navigation frames), then left to rest while a 10 ms timer runs: the longest gap
between its calls, until the overlay's full-quality frame is on screen, is the stall. The
frame's read-back bytes and draw time, the seconds from the last move to full quality, the
longest gap while the frame builds (both sides of it "building") and Blender's own redraw of
the same view with the overlay off come with it. Writes OUT/result.json; tests/bench/bench_refine_stall.py starts it.

    blender --python refine_stall.py -- --out DIR [--count 20000] [--site PATH]...
"""
import argparse
import importlib
import math
import os
import sys
import time

import bpy
import mathutils


def parse(argv):
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", required=True)
    parser.add_argument("--count", type=int, default=20000)
    parser.add_argument("--site", action="append", default=[])
    return parser.parse_args(argv[argv.index("--") + 1:] if "--" in argv else [])


ARGS = parse(sys.argv)
sys.path[:0] = ARGS.site
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
bpy.context.preferences.view.show_splash = False

import hair_scene  # noqa: E402

TICK_S = 0.01
WAIT_S = 900.0


class Stall(hair_scene.TimerSteps):
    def __init__(self):
        self.facts = {}
        super().__init__(ARGS.out)

    def rested_full(self):
        report = self.viewport.last_report()
        return report is not None and report.get("quality") == "full quality" and not report.get("refining")

    def run(self):
        import gpu
        window = bpy.context.window_manager.windows[0]
        self.viewport = importlib.import_module(hair_scene.addon_module() + ".addon.blender.viewport")
        bpy.context.scene.hair_preview.enabled = False
        hair_scene.clear_scene()
        hair = hair_scene.add_particle_hair("Hair", ARGS.count, 4, 1e-4)
        area, region, space = hair_scene.fill_window(window)
        hair_scene.plain_view(space, flat=False)
        yield 0.3
        area, region, space = hair_scene.view3d(window)
        bpy.context.scene.hair_preview.enabled = True
        self.facts.update(blender=bpy.app.version_string, gpu=gpu.platform.renderer_get(),
                          backend=getattr(gpu.platform, "backend_type_get", lambda: "OPENGL")(),
                          window=[region.width, region.height], strands=hair.modifiers["hair"].particle_system
                          .settings.count)
        deadline = time.monotonic() + WAIT_S
        while not self.rested_full():              # the first frames: conversion, shaders
            if time.monotonic() > deadline:
                raise RuntimeError(f"no full-quality frame in {WAIT_S} s: {self.viewport.status()}")
            area.tag_redraw()
            yield 0.2
        r3d = space.region_3d
        for i in range(4):                          # navigation
            r3d.view_rotation = mathutils.Quaternion((0.0, 0.0, 1.0), math.radians(0.5 if i % 2 else -0.5)) \
                @ r3d.view_rotation
            area.tag_redraw()
            yield 0.05
        redraws = []                                # every redraw of the 3D view from here on
        handle = bpy.types.SpaceView3D.draw_handler_add(lambda: redraws.append(time.perf_counter()), (),
                                                        "WINDOW", "POST_PIXEL")
        moved = last = time.perf_counter()
        gaps, qualities, stage_ms = [], [], {}
        while not self.rested_full():
            if time.perf_counter() - moved > WAIT_S:
                raise RuntimeError(f"no full-quality frame {WAIT_S} s after the last move")
            before = (self.viewport.last_report() or {}).get("quality")
            yield TICK_S
            now = time.perf_counter()
            report = self.viewport.last_report() or {}
            gaps.append((now - last, last - moved, before, report.get("quality")))
            last = now
            if not qualities or qualities[-1] != report.get("quality"):
                qualities.append(report.get("quality"))
            stage_ms[str(report.get("quality"))] = report.get("draw_ms")   # the overlay's own, per stage
        bpy.types.SpaceView3D.draw_handler_remove(handle, "WINDOW")
        report = self.viewport.last_report()
        longest = sorted(gaps, reverse=True)[:5]    # (gap, its start after the move, quality before, after)
        building = [g for g, _, a, b in gaps if str(a).startswith("building") and str(b).startswith("building")]
        self.facts.update(longest_gap_s=longest[0][0], longest_gaps=[[round(g, 3), round(t, 3), a, b]
                                                                     for g, t, a, b in longest],
                          longest_building_gap_s=max(building, default=0.0), stage_draw_ms=stage_ms,
                          redraws_after_move_s=[round(t - moved, 3) for t in redraws],
                          full_after_s=time.perf_counter() - moved, ticks=len(gaps),
                          qualities=qualities, read_back_bytes=report["read_back_bytes"],
                          path=report["path"], status=self.viewport.status(), slices=report.get("slices"))
        self.viewport.drop_kept_frames()           # one full-quality redraw, rendered, timed
        with bpy.context.temp_override(window=window, area=area, region=region):
            start = time.perf_counter()
            bpy.ops.wm.redraw_timer(type="DRAW_WIN", iterations=1)
            self.facts["full_redraw_ms"] = (time.perf_counter() - start) * 1e3
        self.facts["full_draw_ms"] = self.viewport.last_report()["draw_ms"]
        bpy.context.scene.hair_preview.enabled = False  # Blender's own redraw of the same view
        with bpy.context.temp_override(window=window, area=area, region=region):
            start = time.perf_counter()
            bpy.ops.wm.redraw_timer(type="DRAW_WIN", iterations=1)
            self.facts["native_redraw_ms"] = (time.perf_counter() - start) * 1e3


bpy.app.timers.register(Stall().tick, first_interval=0.5)
