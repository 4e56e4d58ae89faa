"""How the work grows with the hair: 1k to 1M strands of the procedural groom (8 points each) at
640x360, each size in a process of its own (its peak memory is that size's): the GPU
voxelization of a 128^3 grid, a raster frame (the default Settings: lists, AA, shadows), a
volume frame and an auto frame (lod="auto": the thinned tier's share, capped by the groom's
depth, on the same fixed view, so at a fixed size on screen), wall clock after a warm-up, and
the process's peak resident memory. The exponent k of the least-squares power law time ~
strands^k says how each scales (1: linear). Aim (c): auto's 1M frame at most 2x its 64k frame
(past a few layers deep, more strands change nothing a pixel shows, so should cost nothing).

Run: ``.venv/bin/python tests/bench/bench_scaling.py [--counts 1000,10000,100000,1000000] [--json F]``.
"""
import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time

import numpy as np

COUNTS = (1000, 4000, 16000, 64000, 256000, 1000000)
WIDTH, HEIGHT = 640, 360
WORK = ("voxelize", "raster", "volume", "auto")
AIM_BASE, AIM_TOP, AIM_RATIO = 64000, 1000000, 2.0     # (c): auto's frame at AIM_TOP over AIM_BASE


def measure(strands: int) -> dict:
    """One size, in this process: best of 2 after a warm-up, each kind of work."""
    from hair_preview.addon.groom import scalp_groom
    from hair_preview.addon.render import HairObject, Renderer, Settings, View
    from hair_preview.addon.gpu.gl_context import create_headless_context
    from hair_preview.addon.render.lights import Light
    from hair_preview.addon.render.volume.voxelize import Voxelizer

    gpu = create_headless_context()
    hair = scalp_groom(strands, 8, "wavy", seed=1)
    lo, hi = hair.bbox()
    view = View.frame_bbox(lo, hi, WIDTH, HEIGHT)
    lights = [Light.sun((0.3, 0.6, -1.0), (1.0, 0.97, 0.92), 2.0)]
    out = {"strands": strands, "points": hair.point_count}

    def best(fn) -> float:
        fn()
        times = []
        for _ in range(2):
            start = time.perf_counter()
            fn()
            gpu.ctx.finish()
            times.append((time.perf_counter() - start) * 1e3)
        return min(times)

    voxelizer = Voxelizer(gpu, timing=False)
    out["voxelize_ms"] = best(lambda: voxelizer.run(hair, 128, bbox=(lo, hi), points_changed=True))
    voxelizer.release()
    for kind, settings in (("raster", Settings()), ("volume", Settings(lod="volume", volume_resolution=128)),
                           ("auto", Settings(lod="auto"))):
        renderer = Renderer(gpu)
        obj = HairObject("hair", hair, version=1)
        out[f"{kind}_ms"] = best(lambda: renderer.render([obj], view, lights, settings))
        renderer.release()
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return out


def power_law(counts, values) -> float:
    x, y = np.log(np.asarray(counts, float)), np.log(np.maximum(np.asarray(values, float), 1e-9))
    return float(np.polyfit(x, y, 1)[0]) if len(x) > 1 else math.nan


def auto_aim(rows: list) -> str:
    """Aim (c) on the counts run: auto's AIM_TOP frame over its AIM_BASE frame; where either
    was not run, the largest count over AIM_BASE (else the smallest), named, and not judged."""
    by_count = {r["strands"]: r["auto_ms"] for r in rows}
    base = AIM_BASE if AIM_BASE in by_count else min(by_count)
    top = AIM_TOP if AIM_TOP in by_count else max(by_count)
    ratio = by_count[top] / max(by_count[base], 1e-9)
    aim = f"(c) auto: the 1M frame <= {AIM_RATIO:g}x the 64k frame"
    if (base, top) == (AIM_BASE, AIM_TOP):
        return f"{aim}: {'met' if ratio <= AIM_RATIO else 'missed'} ({ratio:.2f}x)"
    return (f"{aim}: not measured ({', '.join(str(c) for c in (AIM_BASE, AIM_TOP) if c not in by_count)} not run); "
            f"the {top} frame is {ratio:.2f}x the {base} frame")


def main(argv) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", default=",".join(map(str, COUNTS)))
    parser.add_argument("--json", help="write the rows and exponents here too")
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)      # the child: one size, JSON out
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(measure(args.one)))
        return 0
    rows = []
    for count in (int(c) for c in args.counts.split(",")):
        child = subprocess.run([sys.executable, os.path.abspath(__file__), "--one", str(count)],
                               capture_output=True, text=True)
        if child.returncode != 0:
            print(f"{count} strands failed: {child.stderr.strip().splitlines()[-1:]}")
            continue
        rows.append(json.loads(child.stdout.strip().splitlines()[-1]))
        r = rows[-1]
        print(f"{r['strands']:>8} strands: voxelize {r['voxelize_ms']:8.1f} ms, raster {r['raster_ms']:8.1f} ms, "
              f"volume {r['volume_ms']:8.1f} ms, auto {r['auto_ms']:8.1f} ms, peak {r['peak_rss_mb']:7.0f} MB",
              flush=True)
    counts = [r["strands"] for r in rows]
    exponents = {w: round(power_law(counts, [r[f"{w}_ms"] for r in rows]), 3) for w in WORK}
    exponents["peak_rss"] = round(power_law(counts, [r["peak_rss_mb"] for r in rows]), 3)
    print("power-law exponents (time ~ strands^k): " + ", ".join(f"{k} {v}" for k, v in exponents.items()))
    if rows:
        print(auto_aim(rows))
    if args.json:
        with open(args.json, "w") as out:
            json.dump({"rows": rows, "exponents": exponents}, out, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
