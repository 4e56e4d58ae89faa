"""The Blender half of ``regress``: open the scene, plan its shots (addon/jobs/regress/), render
this shard's shots frame by frame with one Renderer, and hand each image to the comparison or
the baseline writer; everything the run writes is staged and renamed together. Every input and
output is checked before the first render (jobs/regress/), and the folders a failed or
interrupted run made (--out, its picture folders, a new --baseline) go with its temporaries."""
from __future__ import annotations

import os
import time
from dataclasses import asdict
from itertools import groupby

import bpy

from ..files.atomic_write import check_folder, check_target, staged_outputs
from ..jobs import regress
from ..render import HairObject, Renderer
from ..strands import HairError
from . import hair_export
from .scene_frame import scene_frame


def cameras_of(scene, names: list, path: str) -> list:
    if not names:
        if scene.camera is None:
            raise HairError("the scene has no camera; name one with --camera", path)
        return [scene.camera.name]
    for name in names:
        obj = scene.objects.get(name)
        if obj is None or obj.type != "CAMERA":
            raise HairError(f"no camera object named {name!r} in the scene", "--camera")
    return list(names)


def run_regress(args) -> int:
    outputs = [(args.junit, "--junit"), (args.html, "--html"), (args.result, "--result")]
    for path, flag in outputs:
        if path:
            check_target(path, flag)
    limits = regress.Thresholds(args.threshold, args.pixel_threshold, args.pixel_level)
    index, count = regress.parse_shard(args.shard)
    folder = args.baseline
    regress.check_baseline_folder(folder, args.update)
    check_folder(args.out, "--out")
    regress.check_apart(outputs, folder, args.out)
    hair_export.open_blend(args.input)
    scene = bpy.context.scene
    frames = regress.parse_frames(args.frames, args.frame, (scene.frame_start, scene.frame_end), args.input)
    cameras = cameras_of(scene, args.camera, args.input)
    shots = regress.plan(frames, cameras)
    mine = regress.shard(shots, index, count)
    meta = _baselines_meta(args, folder, mine)
    renderer = Renderer()
    tier = renderer.gpu.effective_tier(args.tier).name
    start, rows = time.perf_counter(), []
    try:
        if not args.update:
            regress.check_tier(meta, tier, renderer.gpu.renderer, folder, args.allow_tier_change)
        with staged_outputs() as batch:
            batch.folder(os.path.join(args.out, regress.THUMBS), "--out")   # fails here, not after a render
            writer = regress.BaselineWriter(folder, batch) if args.update else None
            for frame, group in groupby(sorted(mine, key=lambda s: (s.frame, s.camera)), key=lambda s: s.frame):
                hair_export.go_to_frame(scene, frame)
                for shot in group:
                    began = time.perf_counter()
                    image = render_shot(renderer, scene, shot, args)
                    rows.append(_shot_row(args, batch, writer, shot, image, limits))
                    rows[-1]["seconds"] = round(time.perf_counter() - began, 3)
            rows.sort(key=lambda r: (r["camera"], r["frame"]))
            result = {"version": regress.RESULT_VERSION, "scene": os.path.basename(args.input), "baseline": folder,
                      "thresholds": asdict(limits), "tier": tier, "renderer": renderer.gpu.renderer,
                      "shard": [index, count], "plan": regress.plan_record(frames, cameras), "out": args.out,
                      "shots": rows,
                      "seconds": round(time.perf_counter() - start, 3)}
            if writer is not None:
                writer.finish({"tier": tier, "renderer": renderer.gpu.renderer, "scene": os.path.basename(args.input),
                               "shots": [r["name"] for r in rows]})
            regress.write_outputs(result, batch, args.result, args.junit, args.html)
    finally:
        renderer.release()
    for row in rows:
        if not row["passed"]:
            print(f"FAIL {row['name']}: {row['reason']}")
    print(f"{sum(r['passed'] for r in rows)} of {len(rows)} shots passed"
          + (f" (shard {index}/{count} of {len(shots)})" if count > 1 else ""))
    return 0 if args.update or args.keep_going else regress.exit_status(result)


def _baselines_meta(args, folder: str, mine: list):
    """baseline.json of a comparing run, every baseline of this shard there (None with --update:
    the baselines' targets checked instead)."""
    if args.update:
        regress.check_baseline_targets(folder, mine, [args.input])
        return None
    missing = regress.missing_baselines(folder, mine)
    if missing:
        shown = ", ".join(os.path.basename(m) for m in missing[:8]) + (" ..." if len(missing) > 8 else "")
        raise HairError(f"{len(missing)} baseline(s) missing: {shown} (make them with --update)", folder)
    return regress.read_meta(folder)


def _shot_row(args, batch, writer, shot, image, limits) -> dict:
    """The shot's row of the result: its baseline written (``writer``, --update) or its verdict
    against the baseline, with its pictures."""
    if writer is not None:
        writer.add(shot, image)
        return {"name": shot.name, "camera": shot.camera, "frame": shot.frame, "passed": True,
                "mean_flip": None, "share_above": None, "reason": "baseline written",
                "files": regress.shot_pictures(args.out, batch, shot, image, None, None)}
    baseline = regress.read_baseline(args.baseline, shot, image.shape)
    row, errors = regress.judge(shot, baseline, image, limits)
    failed = errors if not row["passed"] and errors is not None else None
    row["files"] = regress.shot_pictures(args.out, batch, shot, image, baseline, failed)
    return row


def render_shot(renderer: Renderer, scene, shot, args):
    """The shot's premultiplied RGBA at the scene's current frame."""
    shown = scene_frame(scene, shot.camera, args, mesh_version=shot.frame)
    settings = shown.settings.replace(force_tier=args.tier) if args.tier else shown.settings
    hair = [HairObject(s.name or f"hair {i}", s, version=shot.frame, look=look)
            for i, (s, look) in enumerate(zip(shown.sets, shown.looks))]
    return renderer.render(hair, shown.view, shown.lights, settings, read=("color",), meshes=shown.meshes).color
