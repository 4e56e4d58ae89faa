"""Timings of the volume passes on this machine: ``.venv/bin/python tests/bench/bench_volume.py``.

Voxelization per pass (GPU timer queries, and ctx.finish()-bracketed wall clock where the GL is
software) at several resolutions for both methods, then the raymarch brute force vs mip skipping:
``RaymarchPass.draw`` of the grid alone (the opaque isosurface, ambient occlusion on) into a
ColorDepthTarget, its wall clock bracketed by ctx.finish() and its GPU timer query, and the
same with the clear and the readback. An optional first argument: the strand count (20000).
"""
from __future__ import annotations

import sys
import time

import numpy as np


def main(argv=None) -> int:
    from hair_preview.addon.groom import scalp_groom
    from hair_preview.addon.render import Settings
    from hair_preview.addon.gpu.gl_context import create_headless_context
    from hair_preview.addon.gpu.timers import TimerPool
    from hair_preview.addon.render.fallback_textures import FallbackTextures
    from hair_preview.addon.render.lights import Light
    from hair_preview.addon.render.passes.volume_raymarch import RaymarchPass
    from hair_preview.addon.render.targets import ColorDepthTarget, Readback
    from hair_preview.addon.render.view import View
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
    hair_color = tuple(float(c) for c in hair.color.mean(axis=0)) if hair.color is not None \
        else Settings().default_color
    ctx = gpu.ctx
    rp = RaymarchPass(gpu, gpu.tier)
    target = ColorDepthTarget(gpu, w, h)
    fallbacks = FallbackTextures(ctx)
    timers = TimerPool(ctx, wall=False)                    # the timer query (wall if it reads nothing)

    def frame(settings, grid):
        """(pass wall ms, pass GPU ms, clear + pass + readback ms, colour)."""
        t0 = time.perf_counter()
        target.clear(settings.background_depth)
        target.fbo.use()
        ctx.finish()
        t1 = time.perf_counter()
        gpu_ms = timers.measure("raymarch", lambda: rp.draw(grid, view, lights, settings, hair_color,
                                                            0.0, fallbacks))
        pass_ms = (time.perf_counter() - t1) * 1e3
        color = target.read(("color",), settings.background_depth, Readback())["color"]
        return pass_ms, gpu_ms, (time.perf_counter() - t0) * 1e3, color

    for n in (128, 256):
        grid = vox.run(hair, n, "segment")
        results = {}
        for skip in (False, True):
            s = Settings(ambient_occlusion=True, volume_empty_space_skipping=skip)
            frame(s, grid)                                 # warm up
            results[skip] = frame(s, grid)
        diff = float(np.abs(results[True][3] - results[False][3]).max())
        for skip in (False, True):
            pass_ms, gpu_ms, total_ms, _ = results[skip]
            print(f"raymarch {w}x{h} {n}^3 {'mip skipping' if skip else 'brute force '}: "
                  f"pass wall {pass_ms:.1f} ms (timer query {gpu_ms:.1f} ms), "
                  f"with clear and readback {total_ms:.1f} ms")
        print(f"  max |mip - brute| colour difference: {diff:.2e}")
    fallbacks.release()
    target.release()
    rp.release()
    vox.release()
    gpu.release()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
