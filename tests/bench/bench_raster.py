"""Raster-path frame time against Blender's own engines (issue 3).

Scenes: the demo groom (20k strands × 16 points) and the TressFX ponytail
with 28 follow hairs per guide (~137k strands, the thesis scale), both at
1280×720 from the same camera. Peers in the same run, each after a warm-up
frame: EEVEE (1 render sample: one real-time frame) and Workbench (AA off).
Printed as ratios ours / peer (< 1 means we are faster).

Run: ``make bench`` (or ``.venv/bin/python tests/bench/bench_raster.py [--quick]``).
"""
import math
import os
import sys
import time

import bpy
import numpy as np

from hair_preview.addon.axes import Y_UP_TO_Z_UP, scaled
from hair_preview.addon.blender import hair_io
from hair_preview.addon.blender.scene_builder import build_demo_scene
from hair_preview.addon.blender.scene_view import camera_view, scene_lights
from hair_preview.addon.render import render_frame
from hair_preview.addon.render.gl_context import create_headless_context
from hair_preview.addon.render.settings import Settings
from hair_preview.exporters import tressfx

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data", "tressfx")
WIDTH, HEIGHT = 1280, 720


def timed(fn, repeat):
    fn()  # warm-up frame
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def blender_engine_time(scene, engine, repeat):
    scene.render.engine = engine
    if engine == "BLENDER_EEVEE":
        scene.eevee.taa_render_samples = 1
    else:
        scene.display.render_aa = "OFF"
    return timed(lambda: bpy.ops.render.render(write_still=False), repeat)


def ponytail_scene():
    """The ponytail as a Curves object (Z up, metres) framed by a camera."""
    build_demo_scene(10, 2)
    for obj in list(bpy.data.objects):
        if obj.type in ("CURVES", "MESH"):
            bpy.data.objects.remove(obj)
    groups = tressfx.read_tfxproj(os.path.join(DATA, "ponytail", "ponytail.tfxproj"), follow=28)
    from hair_preview.addon.strands import concatenate
    strands = concatenate(groups).transformed(scaled(Y_UP_TO_Z_UP, 0.01))
    strands.thickness = np.full(strands.point_count, 2e-4, np.float32)
    hair_io.add_curves_object(strands, "Ponytail")
    lo, hi = strands.bbox()
    center, radius = (lo + hi) / 2.0, float(np.linalg.norm(hi - lo)) / 2.0
    camera = bpy.context.scene.camera
    camera.data.sensor_fit = "VERTICAL"
    camera.data.angle = math.radians(40.0)
    camera.location = (center[0], center[1] - radius / math.sin(math.radians(20.0)) * 1.05, center[2])
    camera.rotation_euler = (math.radians(90.0), 0.0, 0.0)


def bench_scene(label, ctx, repeat):
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = WIDTH, HEIGHT, 100
    depsgraph = bpy.context.evaluated_depsgraph_get()
    objects = hair_io.hair_objects(scene)
    strands = hair_io.object_to_strands(objects[0], depsgraph)
    view = camera_view(scene, scene.camera, WIDTH, HEIGHT, depsgraph)
    lo, hi = strands.bbox()
    lights = scene_lights(scene, depsgraph, (lo + hi) / 2.0)
    settings = Settings()
    frame = {}

    def ours():
        frame["f"] = render_frame(strands, view, lights, settings, ctx=ctx)
    t_ours = timed(ours, repeat)
    t_eevee = blender_engine_time(scene, "BLENDER_EEVEE", repeat)
    t_workbench = blender_engine_time(scene, "BLENDER_WORKBENCH", repeat)
    report = frame["f"].report
    gpu = report.get("total_gpu_ms", float("nan"))
    lists = report.get("fragment_lists", {})
    print(f"{label}: {strands.strand_count} strands / {strands.segment_count} segments at {WIDTH}x{HEIGHT}")
    print(f"  ours {t_ours * 1e3:.0f} ms wall (GPU timer sum {gpu:.0f} ms), EEVEE {t_eevee * 1e3:.0f} ms, "
          f"Workbench {t_workbench * 1e3:.0f} ms")
    print(f"  hair coverage {frame['f'].coverage.mean():.3f} of the frame; fragment lists: {lists}")
    print(f"  ratio ours/EEVEE {t_ours / t_eevee:.2f}x, ours/Workbench {t_ours / t_workbench:.2f}x")


def main(argv):
    repeat = 1 if "--quick" in argv else 3
    ctx = create_headless_context()
    build_demo_scene(20000, 16, "wavy", 1)
    bench_scene("demo groom", ctx, repeat)
    if os.path.isdir(DATA):
        ponytail_scene()
        bench_scene("ponytail, 28 follow hairs per guide", ctx, repeat)
    else:
        print("ponytail skipped: shared TressFX data not found")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
