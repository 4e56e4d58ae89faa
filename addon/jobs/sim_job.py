"""``hair_preview simulate``: a hair file's guides stepped through N frames while a named head
motion moves them, written as a point cache (SIM.npz: every frame's points, guides with
their follow hairs) and a per-frame report (REPORT.json). No bpy (the .blend case goes
through blender/cli_verbs.py)."""
from __future__ import annotations

import json
from dataclasses import asdict, replace

import numpy as np

from ..files.atomic_write import check_distinct, check_target, staged_outputs
from ..formats.loading import load_strands, y_up
from ..sim.assets import combined, strands_asset, tfxproj_asset
from ..sim import overrides
from ..sim.motion import parse_motion
from ..sim.params import MAX_ITERATIONS, MAX_SUBSTEPS, PROFILES, SimError, check_fps
from ..sim.simulation import HeadPose, Simulation
from ..strands import HairError

MAX_CACHE_BYTES = 4 << 30     # SIM.npz holds every frame's points: refused past this before stepping
MAX_FRAMES = 100_000


def cache_bytes(frames: int, points: int) -> int:
    return (frames + 1) * points * 12


def write_cache(tmp: str, path: str, frames: np.ndarray, offsets: np.ndarray, fps: float, start: int) -> None:
    """SIM.npz at the temporary ``tmp`` (renamed over ``path`` by the caller's batch):
    ``points`` (frames, P, 3) float32, ``offsets`` (strands + 1), ``fps``, ``frame_start``."""
    if not np.isfinite(frames).all():
        bad = int(np.flatnonzero(~np.isfinite(frames).reshape(len(frames), -1).all(axis=1))[0])
        raise HairError(f"frame {start + bad} holds non-finite points; nothing written", path)
    with open(tmp, "wb") as handle:
        np.savez(handle, points=frames, offsets=offsets.astype(np.int64), fps=np.float64(fps),
                 frame_start=np.int64(start))


def read_cache(path: str) -> dict:
    """A SIM.npz as {points, offsets, fps, frame_start}, checked (HairError naming the path)."""
    from ..files.safe_input import read_file
    import io
    try:
        with np.load(io.BytesIO(read_file(path)), allow_pickle=False) as data:
            out = {k: data[k] for k in ("points", "offsets", "fps", "frame_start")}
    except (KeyError, ValueError, OSError) as exc:
        raise HairError(f"not a simulation cache ({exc})", path) from None
    points, offsets = out["points"], out["offsets"]
    if points.ndim != 3 or points.shape[2] != 3 or offsets.ndim != 1 or len(offsets) < 2 \
            or offsets[0] != 0 or offsets[-1] != points.shape[1] or (np.diff(offsets) < 1).any():
        raise HairError("not a simulation cache (points and offsets disagree)", path)
    return out


def check_arguments(args, up: tuple, units_per_metre: float) -> dict:
    """Every value the flags give, before any file is read (sim/params.py and sim/motion.py say
    why each range keeps the float32 solver finite); returns the --param overrides."""
    if not 1 <= args.frames <= MAX_FRAMES:
        raise HairError(f"{args.frames} frames is outside 1..{MAX_FRAMES}", "--frames")
    try:
        check_fps(args.fps)
    except SimError as exc:
        raise HairError(str(exc), "--fps") from None
    if args.substeps is not None and not 1 <= args.substeps <= MAX_SUBSTEPS:
        raise HairError(f"{args.substeps} substeps is outside 1..{MAX_SUBSTEPS}", "--substeps")
    if args.iterations is not None and not 0 <= args.iterations <= MAX_ITERATIONS:
        raise HairError(f"{args.iterations} iterations is outside 0..{MAX_ITERATIONS}", "--iterations")
    try:
        parse_motion(args.motion, up, (0.0, 0.0, 0.0), units_per_metre)
    except SimError as exc:
        raise HairError(str(exc), "--motion") from None
    return overrides.parse(args.param)


def check_reach(asset, motion, args) -> None:
    """Refuse hair the float32 solver would lose: outside the sizes the renderer draws, or
    carried by the motion (and turned about a far pivot) farther from the origin than
    MAX_DISTANCE_IN_SIZES times its size, where float32 positions are coarser than its segments."""
    from .render_job import MAX_DISTANCE_IN_SIZES, check_hair_scale
    from ..strands import StrandSet, concatenate
    strands = [g.guides if g.follow_rest is None else
               concatenate([g.guides, StrandSet.from_counts(g.follow_rest, g.follow_rest.shape[2])])
               for g in asset.groups]     # the follow hairs too: a .tfxproj's radius can throw them far
    check_hair_scale([concatenate(strands)] if len(strands) > 1 else strands, args.input)
    lo = np.min([s.bbox()[0] for s in strands], axis=0).astype(np.float64)
    hi = np.max([s.bbox()[1] for s in strands], axis=0).astype(np.float64)
    size = float(np.linalg.norm(hi - lo))
    reach = float(np.abs(np.concatenate([lo, hi])).max())
    pivot = float(np.abs(np.asarray(motion.pivot, np.float64)).max())
    moved = abs(motion.amplitude) * motion.units_per_metre if motion.name in ("jump", "teleport") else 0.0
    farthest = reach + (2.0 * pivot if motion.name in ("shake", "turn") else 0.0) + moved
    if farthest > MAX_DISTANCE_IN_SIZES * size:
        raise HairError(f"the motion carries the hair, {size:.3g} units across, up to {farthest:.3g} units from the "
                        f"origin, more than {MAX_DISTANCE_IN_SIZES:g} times its size: float32 positions there are "
                        f"too coarse for its strands; ask for a smaller amplitude", "--motion")


def load_asset(args, kind: str, up: tuple, units_per_metre: float, values: dict):
    """The input's groups with their parameters, each source over the one before: --profile, the
    .tfxsim, the .tfxproj's own lines, --substeps and --iterations, then --param over all."""
    base = replace(PROFILES[args.profile], gravity_direction=tuple(-x for x in up), units_per_metre=units_per_metre,
                   **({"substeps": args.substeps} if args.substeps else {}))
    if kind == "tfxproj":
        asset = tfxproj_asset(args.input, args.follow, args.seed or 0, args.allow_outside, base)
    else:
        loaded = load_strands(args.input, allow_outside=args.allow_outside)
        asset = strands_asset(loaded.strands, base, up)
        asset.sources = loaded.sources
    for g in asset.groups:
        if args.iterations is not None:
            g.params = replace(g.params, local_iterations=args.iterations, length_iterations=args.iterations)
        g.params = replace(g.params, **values)
    return asset


def simulate(args, asset, motion, total_points: int, values: dict) -> tuple:
    """(every frame's points or None without --out, their offsets, the report) of the run."""
    sim = Simulation(asset.groups, args.fps, lambda f: HeadPose(motion.matrix(f / args.fps)), asset.colliders,
                     backend=args.backend)
    try:
        frames = np.empty((args.frames + 1, total_points, 3), np.float32) if args.out else None
        offsets = None
        for f in range(args.frames + 1):
            if f:
                sim.step()
            if frames is not None:
                strands = combined(asset, sim.group_points())
                frames[f] = strands.points
                offsets = strands.offsets
        report = {"input": args.input, "backend": sim.backend,
                  "renderer": sim.gpu.renderer if sim.gpu is not None else "numpy",
                  "fps": args.fps, "motion": asdict(motion), "notes": sim.notes,
                  "overrides": overrides.as_report(values),
                  "frames": [s.as_dict() for s in sim.stats],
                  "settings": {g.group.name: asdict(g.params) for g in sim.groups}}
    finally:
        sim.release()
    return frames, offsets, report


def run(args, units_per_metre: float, kind: str) -> int:
    up = (0.0, 1.0, 0.0) if y_up(kind) else (0.0, 0.0, 1.0)
    values = check_arguments(args, up, units_per_metre)
    outputs = [(args.out, "--out"), (args.report, "--report")]
    for path, flag in outputs:
        if path:
            check_target(path, flag)
    check_distinct(outputs, [args.input])
    asset = load_asset(args, kind, up, units_per_metre, values)
    check_distinct(outputs, asset.sources)
    try:
        motion = parse_motion(args.motion, up, asset.pivot, units_per_metre)
    except SimError as exc:
        raise HairError(str(exc), "--motion") from None
    check_reach(asset, motion, args)
    total_points = sum(g.guides.point_count * (g.follow + 1) for g in asset.groups)
    if args.out and cache_bytes(args.frames, total_points) > MAX_CACHE_BYTES:
        raise HairError(f"{args.frames + 1} frames of {total_points} points is "
                        f"{cache_bytes(args.frames, total_points) / 2**30:.1f} GiB, over the cache's "
                        f"{MAX_CACHE_BYTES >> 30} GiB; ask for fewer frames or --follow 0", "--out")
    frames, offsets, report = simulate(args, asset, motion, total_points, values)
    bad = [s["frame"] for s in report["frames"] if s["nan_count"]]
    if bad:
        raise HairError(f"non-finite points at frame {bad[0]} ({len(bad)} frames); nothing written", args.input)
    text = json.dumps(report, indent=1, allow_nan=False)
    with staged_outputs() as batch:
        if args.out:
            write_cache(batch.add(args.out, ".npz", "--out"), args.out, frames, offsets, args.fps, 0)
        if args.report:
            with open(batch.add(args.report, ".json", "--report"), "w") as handle:
                handle.write(text)
    return 0
