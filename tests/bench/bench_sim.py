"""Strand dynamics benchmark (issue 14, items 7 and 8), the GPU kernels against the numpy
reference in the same run, on the TressFX ponytail guides (4,714 x 16) and bear guides
(48,113 x 4) shaken by the head (``--motion shake``: 30 degrees, 0.6 s), 24 fps.

- ms per step (one frame of 1/24 s, its substeps included) with the follow hairs updated
  (ponytail 28 per guide, bear 19), GPU timer sum and wall clock, against the reference; each
  the best of ``--repeats`` runs (the median step of each), the variants interleaved so that
  a busy spell of the machine hits them alike;
- ``--before``: the GPU step in the layout before issue 25 item 5 too (every strand padded
  to MAX_VERTICES lanes: one strand per work group), in the same runs;
- ``--sweep``: error against run time -- iterations 1..20 (local shape and length alike)
  at the default substeps, and substeps 1..8 at the default iterations, each on both
  backends: the mean length error and the shape residual over the run (the constraints'
  own residuals, addon/sim/simulation.py), and the mean distance from the converged run
  (20 iterations, 8 substeps) as a share of the strand length; a table, and with ``--plot
  FILE`` a plot (log time axis, the default marked).

Run: ``.venv/bin/python tests/bench/bench_sim.py [--repeats R] [--before] [--sweep] [--frames N]
[--plot F.png] [--json F]``.
"""
import argparse
import contextlib
import json
import os
import sys
import time
from dataclasses import replace

import numpy as np

from hair_preview.addon.sim import gpu as sim_gpu
from hair_preview.addon.sim.assets import tfxproj_asset
from hair_preview.addon.sim.motion import parse_motion
from hair_preview.addon.sim.params import MAX_VERTICES, SimParams
from hair_preview.addon.sim.simulation import HeadPose, Simulation

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data", "tressfx")
ASSETS = {"ponytail guides": ("ponytail/ponytail.tfxproj", 28), "bear guides": ("bear/bear.tfxproj", 19)}
FPS = 24.0
DEFAULT = SimParams()
ITERATIONS = (1, 2, 3, 5, 10, 20)
SUBSTEPS = (1, 2, 4, 8)


def load(name: str, follow: int):
    path, _ = ASSETS[name]
    base = SimParams(gravity_direction=(0.0, -1.0, 0.0), units_per_metre=100.0)
    return tfxproj_asset(os.path.join(DATA, path), follow, 0, False, base)


@contextlib.contextmanager
def one_strand_per_group():
    """The GPU solvers made inside take every strand as MAX_VERTICES lanes: one strand per work
    group, thread i on vertex i, the layout before issue 25 item 5."""
    packed = sim_gpu.strand_lanes
    sim_gpu.strand_lanes = lambda n: MAX_VERTICES
    try:
        yield
    finally:
        sim_gpu.strand_lanes = packed


def run(asset, backend: str, frames: int, changes: dict, keep: bool = False) -> dict:
    groups = [replace(g, params=replace(g.params, **changes)) for g in asset.groups]
    motion = parse_motion("shake", asset.up, asset.pivot, 100.0)
    sim = Simulation(groups, FPS, lambda f: HeadPose(motion.matrix(f / FPS)), asset.colliders, backend=backend)
    try:
        sim.step()                      # warm-up (programs, buffers)
        sim.goto(0)
        walls, gpus, follow_ms, tracks = [], [], [], []
        for _ in range(frames):
            stats = sim.step()                      # its wall_ms: the step alone, not the residuals measured after
            start = time.perf_counter()
            points = sim.group_points()
            follow_ms.append((time.perf_counter() - start) * 1e3)
            walls.append(stats.wall_ms)
            gpus.append(stats.gpu_ms)
            if keep:
                tracks.append([g.hair.positions.copy() for g in sim.groups])
        rows = sim.stats[1:]
        return {"backend": sim.backend, "wall_ms": float(np.median(walls)), "gpu_ms": float(np.median(gpus)),
                "follow_ms": float(np.median(follow_ms)), "points": int(sum(len(p) for p in points)),
                "length_error": float(np.mean([s.mean_length_error for s in rows])),
                "shape_residual": float(np.mean([s.shape_residual for s in rows])),
                "substeps": [g.params.substeps for g in sim.groups], "tracks": tracks,
                "nan": int(sum(s.nan_count for s in rows))}
    finally:
        sim.release()


def strand_lengths(asset) -> np.ndarray:
    """Each guide vertex's strand length (the drift's scale)."""
    out = []
    for g in asset.groups:
        n = int(g.guides.points_per_strand[0])
        p = g.guides.points.reshape(-1, n, 3)
        out.append(np.repeat(np.linalg.norm(np.diff(p, axis=1), axis=2).sum(1), n))
    return np.concatenate(out)


def drift(tracks, converged, lengths) -> float:
    """Mean distance from the converged run's vertices over the run, per strand length."""
    return float(np.mean([np.linalg.norm(np.concatenate(a) - np.concatenate(b), axis=1) / np.maximum(lengths, 1e-12)
                          for a, b in zip(tracks, converged)]))


VARIANTS = {"gpu": ("gpu", contextlib.nullcontext), "numpy": ("numpy", contextlib.nullcontext),
            "before": ("gpu", one_strand_per_group)}
BEST_OF = ("wall_ms", "gpu_ms", "follow_ms")


def best_runs(asset, variants: list, frames: int, repeats: int) -> dict:
    """{variant: its first run, each of BEST_OF in it the least over ``repeats`` interleaved runs}."""
    best: dict = {}
    for _ in range(repeats):
        for variant in variants:
            backend, layout = VARIANTS[variant]
            with layout():
                r = run(asset, backend, frames, {})
            kept = best.setdefault(variant, r)
            for key in BEST_OF:
                kept[key] = min(kept[key], r[key])
    return best


def bench(frames: int, names: list, repeats: int = 1, before: bool = False) -> list:
    rows = []
    variants = ["gpu", "numpy"] + (["before"] if before else [])
    for name in names:
        follow = ASSETS[name][1]
        asset = load(name, follow)
        guides = sum(g.guides.strand_count for g in asset.groups)
        best = best_runs(asset, variants, frames, repeats)
        rows += [{"asset": name, "guides": guides, "variant": v, **{k: x for k, x in best[v].items() if k != "tracks"}}
                 for v in variants]
        gpu, ref = best["gpu"], best["numpy"]
        print(f"{name}: {guides} guides, {gpu['points']} points with {follow} follow hairs per guide, "
              f"substeps {gpu['substeps'][0]}, best of {repeats}")
        print(f"  GPU step {gpu['wall_ms']:.1f} ms wall ({gpu['gpu_ms']:.1f} ms GPU timer), follow hairs "
              f"{gpu['follow_ms']:.1f} ms; numpy step {ref['wall_ms']:.1f} ms, follow hairs {ref['follow_ms']:.1f} ms")
        print(f"  GPU {ref['wall_ms'] / max(gpu['wall_ms'], 1e-9):.1f}x faster than the reference per step, "
              f"{(ref['wall_ms'] + ref['follow_ms']) / max(gpu['wall_ms'] + gpu['follow_ms'], 1e-9):.1f}x with "
              f"the follow hairs")
        if before:
            old = best["before"]
            print(f"  one strand per group (before): GPU step {old['wall_ms']:.1f} ms wall ({old['gpu_ms']:.1f} ms "
                  f"GPU timer), {old['wall_ms'] / max(gpu['wall_ms'], 1e-9):.1f}x the packed layout's")
    return rows


def sweep(frames: int, plot: str | None, names: list) -> list:
    rows = []
    for name in names:
        asset = load(name, 0)
        lengths = strand_lengths(asset)
        for backend in ("gpu", "numpy"):
            converged = run(asset, backend, frames, {"local_iterations": 20, "length_iterations": 20,
                                                     "substeps": 8}, keep=True)["tracks"]
            configs = [("iterations", i, {"local_iterations": i, "length_iterations": i}) for i in ITERATIONS]
            configs += [("substeps", s, {"substeps": s}) for s in SUBSTEPS]
            for knob, value, changes in configs:
                r = run(asset, backend, frames, changes, keep=True)
                row = {"asset": name, "backend": r["backend"], "knob": knob, "value": value,
                       "wall_ms": round(r["wall_ms"], 2), "gpu_ms": round(r["gpu_ms"], 2),
                       "length_error": round(r["length_error"], 6), "shape_residual": round(r["shape_residual"], 5),
                       "drift": round(drift(r["tracks"], converged, lengths), 6), "substeps": r["substeps"][0],
                       "nan": r["nan"]}
                rows.append(row)
                print(f"  {name:15} {row['backend']:5} {knob:10} {value:2}: {row['wall_ms']:8.1f} ms wall "
                      f"{row['gpu_ms']:7.1f} GPU, length error {row['length_error']:.5f}, shape residual "
                      f"{row['shape_residual']:.4f}, drift from converged {row['drift']:.5f} (substeps "
                      f"{row['substeps']})", flush=True)
    if plot:
        draw(rows, plot)
    return rows


def draw(rows: list, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = list(dict.fromkeys(r["asset"] for r in rows))
    fig, axes = plt.subplots(2, len(names), figsize=(6 * len(names), 8), squeeze=False)
    for col, name in enumerate(names):
        for row_i, metric in enumerate(("drift", "shape_residual")):
            ax = axes[row_i][col]
            for backend, style in (("gpu", "-"), ("numpy", "--")):
                for knob, marker in (("iterations", "o"), ("substeps", "s")):
                    pts = [r for r in rows if r["asset"] == name and r["backend"] == backend and r["knob"] == knob]
                    if not pts:
                        continue
                    ax.plot([r["wall_ms"] for r in pts], [r[metric] for r in pts], style, marker=marker,
                            label=f"{backend}, {knob}")
                    for r in pts:
                        if (knob, r["value"]) in (("iterations", DEFAULT.local_iterations),
                                                  ("substeps", DEFAULT.clamped(1.0 / FPS)[0].substeps)):
                            ax.plot([r["wall_ms"]], [r[metric]], "k*", markersize=12)
            ax.set_xscale("log")
            ax.set_xlabel("ms per step (wall)")
            ax.set_ylabel(metric.replace("_", " "))
            ax.set_title(f"{name}: {metric.replace('_', ' ')} (star: default)")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main(argv) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--repeats", type=int, default=1, help="runs of each variant, the best kept")
    parser.add_argument("--before", action="store_true",
                        help="also the layout before issue 25 item 5 (one strand per work group)")
    parser.add_argument("--sweep", action="store_true", help="error against run time (items 7)")
    parser.add_argument("--plot", default=None)
    parser.add_argument("--json", default=None)
    parser.add_argument("--only", choices=[n.split()[0] for n in ASSETS], action="append",
                        help="one asset (repeatable; default both)")
    args = parser.parse_args(argv)
    names = [n for n in ASSETS if not args.only or n.split()[0] in args.only]
    if not os.path.isdir(DATA):
        print(f"shared TressFX data not found at {DATA}")
        return 0
    rows = bench(args.frames, names, max(args.repeats, 1), args.before)
    if args.sweep:
        print("error against run time (shake, 24 fps; mean over the run):")
        rows += sweep(args.frames, args.plot, names)
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(rows, handle, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
