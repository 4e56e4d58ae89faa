"""Far LoD benchmark (issue 4), ratios measured in one run at 1280×720:

- raster vs volume frame time at a close and a far distance, for the ponytail
  (28 follow hairs per guide, ~137k strands) and the bear (4 follow hairs per
  guide, ~240k strands; 19 → ~961k, the thesis scale, with --full);
- voxelization time per resolution (64–512) and method (vertex, segment);
- the distance where the volume path becomes the faster one, and the image
  error (mean absolute RGBA difference) of volume vs raster there; per distance also
  the error on hair pixels and the tone error (addon/metrics: sRGB means of 4x4 blocks),
  the difference a LoD switch would show.

Volume frames are animated: the points move every frame, so every frame rebuilds
its grid (a still groom reuses the last grid; that frame time is printed too), and
the share of the frame the rebuild takes is printed beside it. Each case's frames go
through one Renderer kept across them (as the viewport keeps one), the hair a HairObject
whose positions_version moves with the pose, every image read back as render_frame does;
render_frame itself makes and frees a Renderer per call, so it could never reuse a grid.
Run: ``.venv/bin/python tests/bench/bench_lod.py [--full]`` (slow on llvmpipe).
"""
import math
import os
import sys
import time

import numpy as np

from hair_preview.addon.jobs import render_job
from hair_preview.addon.axes import Y_UP_TO_Z_UP, scaled
from hair_preview.addon.metrics import block_tone_error
from hair_preview.addon.render import HairObject, Renderer, Settings, View
from hair_preview.addon.render.renderer import READABLE
from hair_preview.addon.gpu.gl_context import as_gpu_context
from hair_preview.addon.render.lod import projected_size_px
from hair_preview.addon.render.volume import Voxelizer
from hair_preview.addon.strands import concatenate
from hair_preview.addon.formats import tressfx
from poses import animated

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data", "tressfx")
WIDTH, HEIGHT = 1280, 720
VOLUME_REPEAT = 4        # volume frames are cheap and noisy on a shared machine: best of 4


def load(project, follow):
    groups = tressfx.read_tfxproj(os.path.join(DATA, project), follow=follow)
    strands = concatenate(groups).transformed(scaled(Y_UP_TO_Z_UP, 0.01))
    strands.thickness = np.full(strands.point_count, 1.5e-4, np.float32)
    return strands


def view_at(strands, distance_radii):
    lo, hi = strands.bbox()
    center = (lo.astype(np.float64) + hi) / 2.0
    radius = float(np.linalg.norm(hi - lo)) / 2.0
    eye = center + np.array([0.0, -distance_radii * radius, 0.0])
    return View.look_at(eye, center, fov_y_deg=40, width=WIDTH, height=HEIGHT,
                        near=radius * 0.05, far=radius * (distance_radii + 4))


def frame_ms(poses, view, lod, resolution, repeat=2):
    """Best of ``repeat`` frames, each on the next pose (one pose: a still groom), drawn by one
    Renderer after a warm-up frame; a new pose bumps the hair's positions_version."""
    settings = Settings(lod=lod, volume_resolution=resolution)
    lights = render_job.default_lights(view)
    renderer = Renderer(as_gpu_context(None))
    drawn = {"pose": None, "positions": 0}

    def render(strands):
        if drawn["pose"] is not None and strands is not drawn["pose"]:
            drawn["positions"] += 1
        drawn["pose"] = strands
        hair = HairObject("hair", strands, version=0, positions_version=drawn["positions"])
        return renderer.render(hair, view, lights, settings, read=READABLE)

    try:
        render(poses[-1])  # warm-up
        best, best_frame = math.inf, None
        for i in range(repeat):
            t = time.perf_counter()
            frame = render(poses[i % len(poses)])
            ms = (time.perf_counter() - t) * 1e3
            if ms < best:
                best, best_frame = ms, frame
    finally:
        renderer.release()
    return best, best_frame


def compare(label, strands, resolution, distances):
    grid = f"{resolution}³" if resolution else "grid from screen size (nearest power of two to half its pixels, 64..256)"
    print(f"\n{label}: {strands.strand_count} strands / {strands.segment_count} segments, "
          f"volume {grid}, {WIDTH}x{HEIGHT}")
    crossing = None
    poses = animated(strands)
    for d in distances:
        view = view_at(strands, d)
        r_ms, r = frame_ms([strands], view, "raster", resolution)
        v_ms, v = frame_ms(poses, view, "volume", resolution, VOLUME_REPEAT)
        still_ms, _ = frame_ms([strands], view, "volume", resolution, VOLUME_REPEAT)
        err = float(np.abs(r.color - v.color).mean())
        hair = (r.color[..., 3] > 0.01) | (v.color[..., 3] > 0.01)
        hair_err = float(np.abs(r.color - v.color)[hair].mean()) if hair.any() else 0.0
        tone_err = block_tone_error(r.color, v.color)
        px = projected_size_px(strands, view)
        voxel = next(p for p in v.report["passes"] if p["name"] == "voxelize")
        print(f"  distance {d:5.1f} radii ({px:6.0f} px): raster {r_ms:8.0f} ms, volume {v_ms:8.0f} ms "
              f"(rebuild {voxel['gpu_ms']:.0f} ms = {voxel['gpu_ms'] / v_ms:4.0%} of the frame; "
              f"still groom {still_ms:.0f} ms), volume/raster {v_ms / r_ms:5.2f}x, "
              f"image MAE {err:.4f} (on hair pixels {hair_err:.3f}, sRGB 4x4 blocks {tone_err:.3f})"
              f"\n{'':10s}{voxel['reason']}")
        if crossing is None and v_ms < r_ms:
            crossing = (d, px, err)
    if crossing:
        print(f"  volume becomes faster at {crossing[0]:.1f} radii ({crossing[1]:.0f} px on screen), "
              f"image error there {crossing[2]:.4f}")
    else:
        print("  volume never became faster over these distances")


def voxel_times(strands, resolutions):
    print(f"\nvoxelization of {strands.strand_count} strands, rebuilt per frame (new pose each "
          f"time), wall ms per pass with glFinish:")
    gpu = as_gpu_context(None)
    vox = Voxelizer(gpu, wall_clock=True)
    poses = animated(strands)
    for method in ("vertex", "segment"):
        for res in resolutions:
            vox.run(poses[0], res, method)
            grid = vox.run(poses[1], res, method)
            passes = ", ".join(f"{k} {v:.0f}" for k, v in grid.wall_ms.items() if k != "total")
            print(f"  {method:8s} {res:3d}³ {grid.wall_ms['total']:7.0f} ms  ({passes}; "
                  f"{vox.occupied_voxels() / res ** 3:.1%} of the voxels occupied)")
    vox.release()


def main(argv):
    full = "--full" in argv
    if "--voxels-only" in argv:
        voxel_times(load("ponytail/ponytail.tfxproj", 28), (64, 128, 256, 512))
        return 0
    if not os.path.isdir(DATA):
        print("shared TressFX data not found: nothing to benchmark")
        return 0
    ponytail = load("ponytail/ponytail.tfxproj", 28)
    compare("ponytail", ponytail, 0, (1.2, 2.5, 6.0, 12.0, 24.0))
    voxel_times(ponytail, (64, 128, 256) + ((512,) if full else ()))
    bear = load("bear/bear.tfxproj", 4)
    compare("bear (4 follow)", bear, 0, (1.2, 2.5, 12.0, 24.0))
    if full:
        compare("bear (19 follow)", load("bear/bear.tfxproj", 19), 0, (1.2, 2.5, 12.0, 24.0))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
