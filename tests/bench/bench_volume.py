"""Timings of the volume passes on this machine: ``.venv/bin/python tests/bench/bench_volume.py``.

Voxelization per pass (GPU timer queries, and ctx.finish()-bracketed wall clock where the GL is
software) at several resolutions for both methods, then the raymarch brute force vs mip skipping.
"""
from __future__ import annotations

import sys
import time

import numpy as np


def main(argv=None) -> int:
    from hair_preview.addon.groom import scalp_groom
    from hair_preview.addon.render.gl_context import create_headless_context
    from hair_preview.addon.render.lights import Light
    from hair_preview.addon.render.view import View
    from hair_preview.addon.render.volume.raymarch import VolumeSettings, render_volume
    from hair_preview.addon.render.volume.voxelize import Voxelizer
    from poses import animated

    args = list(sys.argv[1:] if argv is None else argv)
    strands = int(args[0]) if args else 20000
    gpu = create_headless_context()
    print(f"renderer: {gpu.renderer}")
    hair = scalp_groom(strands, 16)
    print(f"groom: {hair.strand_count} strands, {hair.point_count} points, {hair.segment_count} segments")
    vox = Voxelizer(gpu, wall_clock=True)
    poses = animated(hair)                                # a new pose per run: a full rebuild
    for n in (64, 128, 256):
        for method in ("vertex", "segment"):
            vox.run(poses[0], n, method)                  # warm up (compile, allocate)
            g = vox.run(poses[1], n, method)
            wall = {k: round(v, 1) for k, v in g.wall_ms.items()}
            gpu_ms = {k: round(v, 2) for k, v in g.timings_ms.items()}
            print(f"voxelize {method:7s} {n:3d}^3: wall {wall}\n{'':22s}gpu  {gpu_ms}")
    lo, hi = hair.bbox()
    w, h = 640, 360
    view = View.frame_bbox(lo, hi, w, h, direction=(0.3, 1.0, -0.2))
    lights = [Light.sun((0.3, 0.5, -1.0), intensity=2.0)]
    for n in (128, 256):
        grid = vox.run(hair, n, "segment")
        results = {}
        for skip in (False, True):
            s = VolumeSettings(empty_space_skipping=skip)
            render_volume(gpu, hair, view.view_matrix, view.projection, w, h, lights, grid=grid, settings=s)
            t = time.perf_counter()
            out = render_volume(gpu, hair, view.view_matrix, view.projection, w, h, lights,
                                grid=grid, settings=s)
            results[skip] = (time.perf_counter() - t, out)
        diff = float(np.abs(results[True][1]["color"] - results[False][1]["color"]).max())
        for skip in (False, True):
            rep = results[skip][1]["report"]
            print(f"raymarch {w}x{h} {n}^3 {'mip skipping' if skip else 'brute force '}: "
                  f"pass wall {rep['wall_ms'].get('raymarch', float('nan')):.1f} ms, "
                  f"with readback {results[skip][0] * 1e3:.1f} ms")
        print(f"  max |mip - brute| colour difference: {diff:.2e}")
    vox.release()
    gpu.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
