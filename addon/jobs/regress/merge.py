"""Shards' RESULT.json files, every field checked, joined into the one result a single run would give."""
from __future__ import annotations

from ...files.atomic_write import check_target, staged_outputs
from ...files.safe_input import json_value, read_json
from ...strands import HairError
from ..limits import MAX_FRAME
from .plan import MAX_FRAMES, MAX_RESULT_BYTES, MAX_SECONDS, MAX_SHOTS, RESULT_VERSION, Shot, plan, shard
from .baselines import _string_list
from .verdict import exit_status
from .outputs import write_outputs


def merge(results: list, paths: list) -> dict:
    """One result from shard results that form one split: one shard count, each index once,
    the same plan, baselines, thresholds, tier and scene, and each shard holding exactly its
    slice of the plan (every count-th shot from its index; the shots' own union where no plan
    is recorded). The shots in plan order."""
    if not results:
        raise HairError("no results to merge", "RESULT")
    first = results[0]
    count = first["shard"][1]
    seen = {}
    for result, path in zip(results, paths):
        if result.get("version") != RESULT_VERSION:
            raise HairError("not a regress result (version)", path)
        for key in ("baseline", "thresholds", "tier", "scene", "plan"):
            if result.get(key) != first.get(key):
                raise HairError(f"its field {key!r} differs from {paths[0]}'s; results of one run merge", path)
        index, n = result["shard"]
        if n != count:
            raise HairError(f"shard {index}/{n} of another split than {paths[0]}'s /{count}", path)
        if not 1 <= index <= n:
            raise HairError(f"field 'shard' is {index}/{n}: no such shard", path)
        if index in seen:
            raise HairError(f"shard {index}/{n} again (also {seen[index]})", path)
        seen[index] = path
    if len(seen) < count:
        lost = [i for i in range(1, count + 1) if i not in seen]
        shown = ", ".join(f"{i}/{count}" for i in lost[:8]) + (" ..." if len(lost) > 8 else "")
        raise HairError(f"missing shard(s) {shown}", paths[0])
    every = planned(first, paths[0]) if "plan" in first else _union(results, paths)
    for result, path in zip(results, paths):
        _check_slice(result, path, every)
    shots = sorted((s for r in results for s in r["shots"]), key=lambda s: (s["camera"], s["frame"]))
    return {**{k: first.get(k) for k in ("version", "scene", "baseline", "thresholds", "tier", "renderer",
                                         "out")},
            **({"plan": first["plan"]} if "plan" in first else {}),
            "flip_implementation": merged_flip(results), "shard": [1, 1], "merged_from": list(paths),
            "shots": shots, "seconds": round(sum(r.get("seconds", 0.0) for r in results), 3)}


def planned(result: dict, where: str) -> list:
    """The shots of a result's recorded plan (checked by check_result)."""
    record = result["plan"]
    frames = [f for a, b in record["frames"] for f in range(a, b + 1)]
    return plan(frames, record["cameras"], where)


def _union(results: list, paths: list) -> list:
    """Without a recorded plan, the plan is the shots the shards hold: each once."""
    owner = {}
    for result, path in zip(results, paths):
        for s in result["shots"]:
            key = Shot(s["camera"], s["frame"])
            if key in owner:
                raise HairError(f"shot {key.name} again (also in {owner[key]})", path)
            owner[key] = path
    return sorted(owner)


def _check_slice(result: dict, path: str, every: list) -> None:
    """The result holds its shard's slice of ``every`` shot, each once, and nothing else."""
    index, count = result["shard"]
    expected = shard(every, index, count)
    held = sorted(Shot(s["camera"], s["frame"]) for s in result["shots"])
    if held == expected:
        return
    for a, b in zip(held, held[1:]):
        if a == b:
            raise HairError(f"shot {a.name} is listed twice", path)
    wanted, planned_shots, holds = set(expected), set(every), set(held)
    extra = next((s for s in held if s not in wanted), None)
    if extra is not None:
        whose = "not in the plan" if extra not in planned_shots else \
            "another shard's (shard I of N holds every N-th shot of the plan from the I-th)"
        raise HairError(f"shot {extra.name} is {whose}, not shard {index}/{count}'s", path)
    lost = [s.name for s in expected if s not in holds]
    raise HairError(f"shard {index}/{count} lacks {len(lost)} of its {len(expected)} shots ({', '.join(lost[:4])}"
                    f"{' ...' if len(lost) > 4 else ''})", path)


def merged_flip(results: list):
    """The shards' FLIP implementation: the one name where they agree, else every name (sorted),
    None where none compared (baselines written)."""
    names = set()
    for r in results:
        named = r.get("flip_implementation") or []
        names.update([named] if isinstance(named, str) else named)
    names = sorted(map(str, names))
    return names[0] if len(names) == 1 else (names or None)



def read_result(path: str) -> dict:
    """A RESULT.json, every field checked (check_result) before anything is done with it."""
    result = read_json(path, "a regress result", MAX_RESULT_BYTES)
    check_result(result, path)
    return result


def _field(record: dict, key: str, kinds: tuple, where: str, label: str, **limits):
    """json_value naming the field by its place in the file (``shots[3].frame``)."""
    if record.get(key, 0) is None and limits.get("required", True):
        raise HairError(f"field {label!r} is null; expected {' or '.join(k.__name__ for k in kinds)}", where)
    return json_value({label: record[key]} if key in record else {}, label, kinds, where, **limits)


def _object(value, where: str, label: str) -> dict:
    if not isinstance(value, dict):
        raise HairError(f"field {label!r} must be an object, not {type(value).__name__}", where)
    return value


def check_plan(record, where: str) -> int:
    """A result's ``plan``: cameras (unique names) and frames as sorted, separate runs [A, B]
    within Blender's frames, at most MAX_FRAMES of them; returns its shot count, at most
    MAX_SHOTS (nothing is built)."""
    _object(record, where, "plan")
    cameras = _string_list({"plan.cameras": record.get("cameras")}, "plan.cameras", where)
    if not cameras or len(set(cameras)) != len(cameras) or not all(cameras):
        raise HairError("field 'plan.cameras' must name each camera once", where)
    runs = _field(record, "frames", (list,), where, "plan.frames")
    frames, last = 0, None
    for i, run in enumerate(runs):
        if not (isinstance(run, list) and len(run) == 2):
            raise HairError(f"field 'plan.frames[{i}]' must be [first, last]", where)
        a, b = (_field({"v": v}, "v", (int,), where, f"plan.frames[{i}]", lo=-MAX_FRAME, hi=MAX_FRAME) for v in run)
        if a > b or (last is not None and a <= last + 1):
            raise HairError(f"field 'plan.frames[{i}]' is {a}..{b}: runs must be sorted, apart and first <= last",
                            where)
        frames, last = frames + b - a + 1, b
        if frames > MAX_FRAMES or frames * len(cameras) > MAX_SHOTS:
            raise HairError(f"field 'plan' holds more than a run's {MAX_FRAMES} frames or {MAX_SHOTS} shots", where)
    if not frames:
        raise HairError("field 'plan.frames' is empty", where)
    return frames * len(cameras)


def _check_shot(row, where: str, label: str) -> None:
    _object(row, where, label)
    camera = _field(row, "camera", (str,), where, f"{label}.camera")
    frame = _field(row, "frame", (int,), where, f"{label}.frame", lo=-MAX_FRAME, hi=MAX_FRAME)
    name = _field(row, "name", (str,), where, f"{label}.name")
    if not camera or name != Shot(camera, frame).name:
        raise HairError(f"field '{label}.name' is {name!r:.60}; camera {camera!r:.60} at frame {frame} is "
                        f"{Shot(camera, frame).name!r:.60}", where)
    _field(row, "passed", (bool,), where, f"{label}.passed")
    figures = [_field(row, key, (int, float), where, f"{label}.{key}", lo=0, hi=1, required=False)
               for key in ("mean_flip", "share_above")]
    if (figures[0] is None) != (figures[1] is None):
        raise HairError(f"fields '{label}.mean_flip' and '{label}.share_above' are both figures or both null",
                        where)
    _field(row, "reason", (str,), where, f"{label}.reason")
    _field(row, "seconds", (int, float), where, f"{label}.seconds", lo=0, hi=MAX_SECONDS, required=False)
    files = _field(row, "files", (dict,), where, f"{label}.files", required=False)
    for key, value in (files or {}).items():
        if not isinstance(value, str) or not value:
            raise HairError(f"field '{label}.files.{key:.40}' must be a file name, not {value!r:.40}", where)


def check_result(result, where: str) -> None:
    """Every field a merge, JUnit or HTML reads: type, range, and shots named as their camera
    and frame; the shard within its count, the count within MAX_SHOTS, and no more shots than
    the shard's slice of the plan holds (so the files of a merge hold at most its plan)."""
    if not isinstance(result, dict):
        raise HairError(f"not a regress result (expected an object, found {type(result).__name__})", where)
    version = json_value(result, "version", (int,), where)
    if version != RESULT_VERSION:
        raise HairError(f"a version {version} regress result; this hair_preview reads version {RESULT_VERSION}",
                        where)
    for key in ("scene", "baseline", "tier", "renderer", "out"):
        if not json_value(result, key, (str,), where):
            raise HairError(f"field {key!r} is empty", where)
    thresholds = json_value(result, "thresholds", (dict,), where)
    for key in ("flip", "pixel", "level"):
        _field(thresholds, key, (int, float), where, f"thresholds.{key}", lo=0)
    shard_field = json_value(result, "shard", (list,), where)
    if len(shard_field) != 2:
        raise HairError("field 'shard' must be [index, count]", where)
    count = _field({"c": shard_field[1]}, "c", (int,), where, "shard[1]", lo=1, hi=MAX_SHOTS)
    _field({"i": shard_field[0]}, "i", (int,), where, "shard[0]", lo=1, hi=count)
    planned_count = check_plan(json_value(result, "plan", (dict,), where), where)
    shots = json_value(result, "shots", (list,), where)
    share = len(range(shard_field[0] - 1, planned_count, count))
    if len(shots) > share:      # fewer: merge names the shots missing
        raise HairError(f"field 'shots' holds {len(shots)}; shard {shard_field[0]}/{count} of its plan's "
                        f"{planned_count} shots holds {share}", where)
    for i, row in enumerate(shots):
        _check_shot(row, where, f"shots[{i}]")
    json_value(result, "seconds", (int, float), where, lo=0, hi=MAX_SECONDS, required=False)
    named = result.get("flip_implementation")
    if named is not None and not isinstance(named, str):
        _string_list(result, "flip_implementation", where)
    _string_list(result, "merged_from", where, required=False)


def merge_files(paths: list, junit_path=None, html_path=None, result_path=None) -> int:
    """``regress-merge``: the shards' results as one; exit 0 when every shot passed, else 1."""
    for path, flag in ((junit_path, "--junit"), (html_path, "--html"), (result_path, "--result")):
        if path:
            check_target(path, flag)
    results = [read_result(p) for p in paths]
    merged = merge(results, list(paths))
    with staged_outputs() as batch:
        write_outputs(merged, batch, result_path, junit_path, html_path)
    for s in merged["shots"]:
        if not s["passed"]:
            print(f"FAIL {s['name']}: {s['reason']}")
    print(f"{sum(s['passed'] for s in merged['shots'])} of {len(merged['shots'])} shots passed")
    return exit_status(merged)
