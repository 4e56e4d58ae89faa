"""Regression workflow benchmark (issue 15, item 6): seconds per frame of a 24-frame
regression of the demo groom (20k strands x 16 points, its camera, the hair's transform
animated over the frames), through the regress verb (one process: open, render every frame
with one Renderer kept, compare with the baselines, write the pictures), against the same
frames rendered by EEVEE at one sample through ``bpy.ops.render.render`` in the same
process, frame by frame (``scene.frame_set``).

Also the determinism of a frame (item 4): each frame rendered twice in a row by one Renderer
and once by a fresh one, the largest |difference| in any channel (linked lists append with
atomics, so fragments beyond the sorted ones blend in arrival order).

Run: ``.venv/bin/python tests/bench/bench_regress.py [--frames N] [--size WxH]``.
"""
import argparse
import os
import subprocess
import sys
import tempfile
import time

import bpy
import numpy as np

from hair_preview.addon.blender.cli_verbs import scene_frame
from hair_preview.addon.blender.properties import registered
from hair_preview.addon.blender.scene_builder import build_demo_scene
from hair_preview.addon.render import HairObject, Renderer

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


class Args:
    input, lod, transparency = "bench.blend", None, None

    def __init__(self, width, height):
        self.width, self.height = width, height


def demo(path: str, frames: int, width: int, height: int) -> None:
    hair = build_demo_scene(20000, 16, "wavy", 1)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = width, height, 100
    hair.location = (0.0, 0.0, 0.0)
    hair.keyframe_insert("location", frame=1)
    hair.location = (0.05, 0.0, 0.03)
    hair.keyframe_insert("location", frame=frames)
    bpy.ops.wm.save_as_mainfile(filepath=path)


def regress_seconds(blend: str, folder: str, frames: int, width: int, height: int, update: bool) -> float:
    args = [sys.executable, "-m", "hair_preview", "regress", blend, "--baseline", os.path.join(folder, "base"),
            "--frames", f"1..{frames}", "--width", str(width), "--height", str(height),
            "--out", os.path.join(folder, "out")] + (["--update"] if update else [])
    start = time.perf_counter()
    res = subprocess.run(args, capture_output=True, text=True, cwd=REPO)
    if res.returncode not in (0, 1):
        raise SystemExit(res.stderr)
    return time.perf_counter() - start


def eevee_seconds(frames: int) -> float:
    scene = bpy.context.scene
    items = {e.identifier for e in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    scene.render.engine = "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in items else "BLENDER_EEVEE"
    scene.eevee.taa_render_samples = 1
    scene.frame_set(1)
    bpy.ops.render.render(write_still=False)          # warm-up: shaders compiled
    start = time.perf_counter()
    for frame in range(1, frames + 1):
        scene.frame_set(frame)
        bpy.ops.render.render(write_still=False)
    return time.perf_counter() - start


def determinism(frames: int, width: int, height: int) -> float:
    scene = bpy.context.scene
    worst = 0.0
    kept = Renderer()
    try:
        for frame in range(1, frames + 1, max(frames // 4, 1)):
            scene.frame_set(frame)
            sets, looks, view, lights, settings = scene_frame(scene, "", Args(width, height))
            hair = [HairObject("hair", sets[0], version=frame, look=looks[0])]
            first = kept.render(hair, view, lights, settings, read=("color",)).color
            again = kept.render(hair, view, lights, settings, read=("color",)).color
            fresh_renderer = Renderer()
            fresh = fresh_renderer.render(hair, view, lights, settings, read=("color",)).color
            fresh_renderer.release()
            worst = max(worst, float(np.abs(first - again).max()), float(np.abs(first - fresh).max()))
    finally:
        kept.release()
    return worst


def main(argv) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--size", default="640x360")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    with tempfile.TemporaryDirectory() as folder, registered():
        blend = os.path.join(folder, "demo.blend")
        demo(blend, args.frames, width, height)
        update = regress_seconds(blend, folder, args.frames, width, height, update=True)
        compare = regress_seconds(blend, folder, args.frames, width, height, update=False)
        eevee = eevee_seconds(args.frames)
        worst = determinism(args.frames, width, height)
    n = args.frames
    print(f"demo groom, {n} frames at {width}x{height} (the process's start and the scene's opening included):")
    print(f"  regress (compare): {compare / n:.2f} s per frame; --update {update / n:.2f} s per frame")
    print(f"  EEVEE 1 sample, bpy.ops.render.render per frame (same scene, this process): {eevee / n:.2f} s per frame")
    print(f"  regress {eevee / compare:.2f}x the speed of EEVEE's frames")
    print(f"  determinism: largest |difference| between two renders of a frame (kept and fresh renderer): {worst:.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
