"""Regression renders for pipelines (``hair_preview regress`` / ``regress-merge``), the part
without bpy: the shots of a run (frame x camera, sorted, so shards are deterministic slices),
the baselines (one EXR per shot and ``baseline.json`` saying what rendered them), the
verdict per shot (addon.metrics: mean FLIP, and the share of pixels above a FLIP level), and
what a run writes -- RESULT.json, JUnit XML, an HTML summary with thumbnails, failures first,
and per failure its FLIP map and a side-by-side (baseline | new | error). Both results name the
FLIP that judged (``flip_implementation``: flip-evaluator or the numpy one, addon.metrics).

A run renders through blender/cli_verbs.regress_blend; shards run anywhere and
``merge`` joins their RESULT.json files into the one summary a single run would give.

Every file read here is hostile until checked (files/safe_input.py): baseline.json and
RESULT.json are read from regular files only, size-capped, and validated field by field
(types, ranges, each shot's name the one its camera and frame give) before anything is written;
a baseline EXR's header is read before its pixels, so a file that claims a frame larger than
this run's renders costs nothing. A merge takes only results that form one split: each shard
once, of one count, one plan (frames x cameras), baselines and thresholds, each holding exactly
its slice of the plan."""
from __future__ import annotations

import contextlib
import html
import json
import math
import os
import re
import struct
import sys
import tempfile
from dataclasses import dataclass
from xml.sax.saxutils import escape, quoteattr

import numpy as np
import OpenEXR

from .files.atomic_write import (check_distinct, check_folder, check_outside, check_target, inside,
                                      staged_outputs)
from .files.safe_input import json_value, read_file, read_json
from . import exr_child
from .cli import MAX_FRAME
from .metrics import flip_implementation, image_error, srgb_composite
from .png_file import error_colours, png_bytes
from .strands import HairError

META = "baseline.json"
RESULT_VERSION = 1
THUMB_WIDTH = 240
THUMBS, FAILURES = "thumbs", "failures"     # --out's picture folders
MAX_FRAMES = 100_001        # a run's frames (farm/flamenco/hair_regress.js says the same)
MAX_SHOTS = 1 << 20         # a run's shots (frames x cameras), and so the most shards it splits into
MAX_RESULT_BYTES = 1 << 30  # RESULT.json: at most ~600 bytes a shot (a failure's row with its pictures)
MAX_META_BYTES = 64 << 20   # baseline.json: the shots' names
MAX_SECONDS = 1e9           # a time in a result; more is no run of ours
MAX_CHANNELS = 16           # a baseline holds R, G, B, A (a few more from elsewhere are read and ignored)
EXR_MAGIC = 20000630
EXR_HEADER_BYTES = 1 << 16
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]")
_FRAME_TEXT = r"-?[0-9]{1,9}"


@dataclass(frozen=True, order=True)
class Shot:
    camera: str
    frame: int

    @property
    def name(self) -> str:
        """The shot's file stem: the camera's name made safe for files, and the frame."""
        return f"{_UNSAFE.sub('_', self.camera) or '_'}.{self.frame:06d}"


@dataclass(frozen=True)
class Thresholds:
    flip: float = 0.05          # a shot fails above this mean FLIP
    pixel: float = 0.01         # ... or when more than this share of pixels is above `level`
    level: float = 0.1          # per-pixel FLIP level

    def __post_init__(self):
        for name, flag in (("flip", "--threshold"), ("pixel", "--pixel-threshold"), ("level", "--pixel-level")):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise HairError(f"must be finite and >= 0, got {value}", flag)


def _check_frame(frame: int, where: str) -> int:
    if not -MAX_FRAME <= frame <= MAX_FRAME:
        raise HairError(f"frame {frame} is outside Blender's {-MAX_FRAME}..{MAX_FRAME}", where)
    return frame


def frame_range(text: str) -> tuple:
    """``--frames A..B``: (A, B), both within Blender's frames, A <= B, at most a run's frames."""
    match = re.fullmatch(rf"\s*({_FRAME_TEXT})\s*\.\.\s*({_FRAME_TEXT})\s*", text)
    if not match or int(match.group(1)) > int(match.group(2)):
        raise HairError(f"expected A..B with A <= B (frames within {-MAX_FRAME}..{MAX_FRAME}), got {text!r:.80}",
                        "--frames")
    a, b = (_check_frame(int(match.group(i)), "--frames") for i in (1, 2))
    if b - a >= MAX_FRAMES:
        raise HairError(f"{b - a + 1} frames is more than a run's {MAX_FRAMES}", "--frames")
    return a, b


def parse_frames(ranges, singles, default: tuple, source: str = "--frames") -> list:
    """Frames from ``--frames A..B`` (each) and ``--frame N`` (each), sorted and unique; the
    scene's own range (``default``, read from ``source``) when neither is given."""
    frames = set(_check_frame(int(f), "--frame") for f in singles or ())
    for text in ranges or ():
        a, b = frame_range(text)
        frames.update(range(a, b + 1))
        if len(frames) > MAX_FRAMES:
            raise HairError(f"{len(frames)} frames or more in all is more than a run's {MAX_FRAMES}", "--frames")
    if not frames:
        a, b = int(default[0]), int(default[1])
        if b - a >= MAX_FRAMES:
            raise HairError(f"the scene's frames {a}..{b} are more than a run's {MAX_FRAMES}; pick some with --frames",
                            source)
        frames.update(range(a, b + 1))
    return sorted(frames)


def parse_shard(text: str | None) -> tuple:
    if text is None:
        return 1, 1
    match = re.fullmatch(r"\s*([0-9]{1,9})\s*/\s*([0-9]{1,9})\s*", text)
    if not match or not 1 <= int(match.group(1)) <= int(match.group(2)) <= MAX_SHOTS:
        raise HairError(f"expected I/N with 1 <= I <= N <= {MAX_SHOTS}, got {text!r:.80}", "--shard")
    return int(match.group(1)), int(match.group(2))


def plan(frames: list, cameras: list, where: str = "--camera") -> list:
    """Every (camera, frame) shot, sorted: the order shards slice and summaries list."""
    cameras = list(dict.fromkeys(cameras))
    if len(frames) * len(cameras) > MAX_SHOTS:
        raise HairError(f"{len(frames)} frames x {len(cameras)} cameras is more than a run's {MAX_SHOTS} shots",
                        where)
    shots = sorted(Shot(c, f) for c in cameras for f in frames)
    names = {}
    for shot in shots:
        other = names.setdefault(shot.name, shot)
        if other != shot:
            raise HairError(f"cameras {other.camera!r} and {shot.camera!r} give the same file name {shot.name!r}",
                            where)
    return shots


def plan_record(frames: list, cameras: list) -> dict:
    """The plan as a result records it: the cameras, sorted, and the frames as runs [A, B]."""
    runs = []
    for frame in sorted(set(frames)):
        if runs and runs[-1][1] == frame - 1:
            runs[-1][1] = frame
        else:
            runs.append([frame, frame])
    return {"cameras": sorted(set(cameras)), "frames": runs}


def shard(shots: list, index: int, count: int) -> list:
    """The ``index``-th (from 1) of ``count`` slices: every count-th shot from index - 1."""
    return shots[index - 1::count]


# -- baselines -------------------------------------------------------------------------------
def baseline_path(folder: str, shot: Shot) -> str:
    return os.path.join(folder, shot.name + ".exr")


def check_baseline_folder(folder: str, update: bool) -> None:
    """``--baseline``: a folder of baselines to compare with, or (``--update``) one that can be
    written or made."""
    if update:
        check_folder(folder, "--baseline")
        return
    if not folder:
        raise HairError("the folder path is empty", "--baseline")
    if not os.path.isdir(folder):
        what = "no such folder" if not os.path.exists(folder) else "not a folder"
        raise HairError(f"--baseline: {what} (make the baselines with --update)", folder)


def check_apart(outputs, baseline: str, out: str) -> None:
    """Before any work: no report (``outputs``: (path, flag) pairs) inside the --baseline folder
    or --out's picture folders, and no picture folder inside the baselines."""
    check_outside(outputs, baseline, "the --baseline folder")
    for sub in (THUMBS, FAILURES):
        pictures = os.path.join(out, sub)
        check_outside(outputs, pictures, f"--out's {sub}/ folder, where this run's pictures go")
        if inside(pictures, baseline):
            raise HairError(f"--out puts its {sub}/ pictures inside the --baseline folder; give another --out", out)


def check_baseline_targets(folder: str, shots: list, sources: list) -> None:
    """``--update``: every baseline this run replaces can be replaced (not a folder, a FIFO, ...)
    and none is an input."""
    targets = [(baseline_path(folder, s), "--baseline") for s in shots] + [(os.path.join(folder, META), "--baseline")]
    if os.path.isdir(folder):
        for path, flag in targets:
            check_target(path, flag)
    check_distinct(targets, sources)


def _string_list(record: dict, key: str, where: str, required: bool = True):
    value = json_value(record, key, (list,), where, required=required)
    for i, item in enumerate(value or ()):
        if not isinstance(item, str):
            raise HairError(f"field '{key}[{i}]' must be str, not {type(item).__name__}", where)
    return value


def read_meta(folder: str) -> dict:
    """baseline.json, validated ({} when the folder has none)."""
    path = os.path.join(folder, META)
    if not os.path.lexists(path):
        return {}
    meta = read_json(path, "a baseline description", MAX_META_BYTES)
    if not isinstance(meta, dict):
        raise HairError(f"not a baseline description (expected an object, found {type(meta).__name__})", path)
    json_value(meta, "tier", (str,), path)
    for key in ("renderer", "scene"):
        json_value(meta, key, (str,), path, required=False)
    _string_list(meta, "shots", path, required=False)
    return meta


def missing_baselines(folder: str, shots: list) -> list:
    """The shots' baselines that are not there; one there but not a regular file (a FIFO, a
    folder, a link to a device) or without an EXR header is refused."""
    missing = []
    for shot in shots:
        path = baseline_path(folder, shot)
        if not os.path.lexists(path):
            missing.append(path)
        else:
            exr_header(path)        # a regular file with an EXR header, before any render
    return missing


def check_tier(meta: dict, tier: str, renderer: str, folder: str, allow: bool) -> None:
    """Baselines rendered at another GL tier differ by design (no linked lists at 3.3): a
    comparison across tiers is refused unless asked for."""
    theirs = meta.get("tier")
    if theirs and theirs != tier and not allow:
        raise HairError(f"the baselines were rendered at GL tier {theirs} ({meta.get('renderer', '?')}), this run "
                        f"is tier {tier} ({renderer}); compare across tiers with --allow-tier-change", folder)


def exr_header(path: str) -> tuple:
    """(height, width, channels) from an EXR's first header, before any pixel is read."""
    data = read_file(path, head=EXR_HEADER_BYTES)
    if len(data) < 8 or struct.unpack_from("<i", data)[0] != EXR_MAGIC:
        raise HairError("not an EXR file (no EXR magic number)", path)
    attributes, pos = {}, 8
    while True:
        name_end = data.find(b"\0", pos, pos + 256)
        if name_end < 0:
            raise HairError(f"not a readable baseline EXR (its header is cut off or over {EXR_HEADER_BYTES} bytes)",
                            path)
        name, pos = data[pos:name_end], name_end + 1
        if not name:
            break
        type_end = data.find(b"\0", pos, pos + 256)
        if type_end < 0 or type_end + 5 > len(data):
            raise HairError("not a readable baseline EXR (a header attribute is cut off)", path)
        size = struct.unpack_from("<i", data, type_end + 1)[0]
        pos = type_end + 5
        if size < 0 or pos + size > len(data):
            raise HairError("not a readable baseline EXR (a header attribute is cut off)", path)
        attributes[name] = (data[name_end + 1:type_end], data[pos:pos + size])
        pos += size
    kind, box = attributes.get(b"dataWindow", (b"", b""))
    if kind != b"box2i" or len(box) != 16:
        raise HairError("not a readable baseline EXR (no dataWindow in its header)", path)
    x0, y0, x1, y1 = struct.unpack("<4i", box)
    if x1 < x0 or y1 < y0:
        raise HairError(f"not a readable baseline EXR (an empty dataWindow {x0},{y0}..{x1},{y1})", path)
    chlist, count, pos = attributes.get(b"channels", (b"", b"\0"))[1], 0, 0
    while 0 <= pos < len(chlist) and chlist[pos:pos + 1] != b"\0":   # name, NUL, 16 bytes of layout
        pos = chlist.find(b"\0", pos)
        pos, count = (pos + 17, count + 1) if pos >= 0 else (-1, count)
    return y1 - y0 + 1, x1 - x0 + 1, count


@contextlib.contextmanager
def _stderr_captured():
    """fd 2 into a temporary file for the block (OpenEXR's C library prints its complaints
    there); yields a function that returns what was printed."""
    with tempfile.TemporaryFile() as captured:
        sys.stderr.flush()
        saved = os.dup(2)
        try:
            os.dup2(captured.fileno(), 2)
            yield lambda: (captured.seek(0), captured.read().decode("utf-8", "replace"))[1]
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def read_baseline(folder: str, shot: Shot, shape: tuple | None = None) -> np.ndarray:
    """The shot's baseline as float32 RGBA. Given the run's ``shape`` (height, width), a
    baseline of another size is not read: a zero-stride view of its size stands for it (judge
    fails the shot on its size), so a header claiming 60000² pixels allocates nothing."""
    path = baseline_path(folder, shot)
    height, width, count = exr_header(path)
    if shape is not None and (height, width) != tuple(shape[:2]):
        return np.broadcast_to(np.zeros(4, np.float32), (height, width, 4))
    if count > MAX_CHANNELS:
        raise HairError(f"the EXR holds {count} channels; a baseline holds R, G, B and A", path)
    try:
        if exr_child.wanted():
            channels = exr_child.read(path)
        else:
            with _stderr_captured() as printed:
                try:
                    with OpenEXR.File(path) as exr:
                        channels = {name: np.array(ch.pixels) for name, ch in exr.channels().items()}
                except Exception as exc:  # noqa: BLE001 - OpenEXR raises bare RuntimeErrors: name the file
                    said = printed().strip().splitlines()
                    raise HairError(f"not a readable baseline EXR ({exc}{'; ' + said[-1] if said else ''})",
                                    path) from None
        if "RGBA" in channels and channels["RGBA"].ndim == 3:
            rgba = channels["RGBA"]
        elif all(c in channels for c in "RGBA"):
            rgba = np.stack([channels[c] for c in "RGBA"], axis=-1)
        else:
            raise HairError("a baseline needs R, G, B and A channels", path)
        rgba = np.asarray(rgba, np.float32)
    except HairError:
        raise
    except (ValueError, TypeError) as exc:     # channels of other sizes (subsampled) or kinds
        raise HairError(f"not a baseline's R, G, B and A channels ({exc})", path) from None
    if rgba.shape != (height, width, 4):
        raise HairError(f"its pixels are {rgba.shape}, its header says {height}x{width} RGBA", path)
    if not np.isfinite(rgba).all():
        raise HairError("the baseline holds non-finite pixels", path)
    return rgba


class BaselineWriter:
    """``--update``: every shot's EXR and baseline.json staged beside the old ones and
    renamed only when all are written (an interrupted update leaves the old baselines)."""

    def __init__(self, folder: str, batch):
        self.folder, self.batch = folder, batch
        batch.folder(folder, "--baseline")

    def add(self, shot: Shot, rgba: np.ndarray) -> None:
        path = baseline_path(self.folder, shot)
        check_target(path, "--baseline")
        tmp = self.batch.add(path, ".exr", "--baseline")
        channels = {c: np.ascontiguousarray(rgba[..., i], np.float32) for i, c in enumerate("RGBA")}
        header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
        if exr_child.wanted():
            exr_child.write(tmp, header, channels)      # a Blender program: its own OpenEXR collides
        else:
            OpenEXR.File(header, channels).write(tmp)

    def finish(self, meta: dict) -> None:
        path = os.path.join(self.folder, META)
        with open(self.batch.add(path, ".json", "--baseline"), "w") as handle:
            json.dump(meta, handle, indent=1, allow_nan=False)


# -- verdicts and pictures -------------------------------------------------------------------
def thumbnail(image: np.ndarray, width: int = THUMB_WIDTH) -> np.ndarray:
    step = max(int(math.ceil(image.shape[1] / width)), 1)
    h, w = image.shape[0] // step * step, image.shape[1] // step * step
    if not h or not w:
        return image
    return image[:h, :w].reshape(h // step, step, w // step, step, -1).mean(axis=(1, 3))


def judge(shot: Shot, baseline: np.ndarray, image: np.ndarray, limits: Thresholds) -> tuple:
    """(row, FLIP map or None): the row says pass or fail with the figures; a frame of
    another size fails without a map."""
    row = {"name": shot.name, "camera": shot.camera, "frame": shot.frame}
    if baseline.shape != image.shape:
        return {**row, "passed": False, "mean_flip": None, "share_above": None,
                "reason": f"size {image.shape[1]}x{image.shape[0]} against the baseline's "
                          f"{baseline.shape[1]}x{baseline.shape[0]}"}, None
    error, errors = image_error(baseline, image, level=limits.level)
    passed = error.mean_flip <= limits.flip and error.share_above <= limits.pixel
    reason = "" if passed else (f"mean FLIP {error.mean_flip:.5f} (limit {limits.flip:g}), "
                                f"{100 * error.share_above:.3f} % of pixels above FLIP {limits.level:g} "
                                f"(limit {100 * limits.pixel:g} %)")
    return {**row, "passed": bool(passed), "mean_flip": round(error.mean_flip, 6),
            "share_above": round(error.share_above, 6), "reason": reason}, errors


def shot_pictures(out: str, batch, shot: Shot, image: np.ndarray, baseline, errors) -> dict:
    """Staged PNGs: every shot's thumbnail; for a failure its FLIP map and baseline | new |
    error side by side. Paths relative to ``out``."""
    files = {"thumbnail": os.path.join(THUMBS, shot.name + ".png")}
    shown = srgb_composite(image)
    pictures = [(files["thumbnail"], thumbnail(shown))]
    if errors is not None:
        files["flip_map"] = os.path.join(FAILURES, shot.name + "_flip.png")
        files["side_by_side"] = os.path.join(FAILURES, shot.name + "_side.png")
        pictures += [(files["flip_map"], error_colours(errors)),
                     (files["side_by_side"],
                      np.concatenate([srgb_composite(baseline), shown, error_colours(errors)], axis=1))]
    for rel, picture in pictures:
        path = os.path.join(out, rel)
        batch.folder(os.path.dirname(path), "--out")      # removed again should the run fail
        with open(batch.add(path, ".png", "--out"), "wb") as handle:
            handle.write(png_bytes(picture))
    return files


# -- results ---------------------------------------------------------------------------------
def exit_status(result: dict) -> int:
    return 0 if all(r["passed"] for r in result["shots"]) else 1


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


def judged_by(result: dict):
    """The FLIP behind the result's verdicts: what it says, or (a run of this process) the one
    addon.metrics runs here; None where no shot was compared."""
    if "flip_implementation" in result:
        return result["flip_implementation"]
    return flip_implementation() if any(s.get("mean_flip") is not None for s in result["shots"]) else None


def junit(result: dict) -> str:
    """JUnit XML: one test case per shot (camera as the class, the frame as the name), the
    failure text with the figures."""
    shots = result["shots"]
    failures = sum(not s["passed"] for s in shots)
    suite = f"hair_preview.regress.{result.get('scene', 'scene')}"
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<testsuites tests="{len(shots)}" failures="{failures}">',
             f'<testsuite name={quoteattr(suite)} tests="{len(shots)}" failures="{failures}" errors="0" '
             f'time="{result.get("seconds", 0.0):.3f}">']
    for s in shots:
        head = (f'<testcase classname={quoteattr(suite + "." + s["camera"])} name={quoteattr("frame %d" % s["frame"])} '
                f'time="{s.get("seconds", 0.0):.3f}"')
        if s["passed"]:
            lines.append(head + "/>")
        else:
            text = f"{s['name']}: {s['reason']}"
            lines += [head + ">", f"<failure message={quoteattr(text)}>{escape(text)}</failure>", "</testcase>"]
    lines += ["</testsuite>", "</testsuites>"]
    return "\n".join(lines) + "\n"


def summary_html(result: dict, out: str, page_path: str) -> str:
    """Every shot's thumbnail, failures first (with their side-by-side)."""
    try:
        base = os.path.relpath(out, os.path.dirname(os.path.abspath(page_path)) or ".")
    except ValueError:          # another drive (Windows)
        base = os.path.abspath(out)
    shots = sorted(result["shots"], key=lambda s: (s["passed"], s["camera"], s["frame"]))
    failed = sum(not s["passed"] for s in shots)
    cells = []
    for s in shots:
        files = s.get("files", {})
        picture = files.get("side_by_side") or files.get("thumbnail")
        img = f'<img src="{html.escape(os.path.join(base, picture))}" loading="lazy">' if picture else ""
        verdict = "pass" if s["passed"] else "FAIL"
        figures = "" if s["mean_flip"] is None else f"mean FLIP {s['mean_flip']:.5f}, above level {s['share_above']:.4f}"
        cells.append(f'<div class="shot {verdict.lower()}"><b>{verdict}</b> {html.escape(s["camera"])} frame '
                     f'{s["frame"]}<br>{html.escape(figures)}<br>{html.escape(s.get("reason", ""))}<br>{img}</div>')
    t = result["thresholds"]
    judge_flip = judged_by(result)
    judge_flip = ", ".join(judge_flip) if isinstance(judge_flip, list) else judge_flip or "none recorded"
    return f"""<!doctype html><meta charset="utf-8"><title>Hair regression: {html.escape(str(result.get('scene')))}</title>
<style>body{{font:14px sans-serif}} .shot{{display:inline-block;vertical-align:top;margin:6px;padding:6px;border:1px solid #ccc}}
.fail{{border-color:#c00;background:#fee}} img{{display:block;max-width:100%}}</style>
<h1>{html.escape(str(result.get('scene')))}: {failed} of {len(shots)} shots failed</h1>
<p>Baselines {html.escape(str(result.get('baseline')))}; limits: mean FLIP {t['flip']:g}, at most
{100 * t['pixel']:g} % of pixels above FLIP {t['level']:g}; GL tier {html.escape(str(result.get('tier')))}
({html.escape(str(result.get('renderer')))}); FLIP by {html.escape(judge_flip)}.</p>
{''.join(cells)}
"""


def write_outputs(result: dict, batch, result_path=None, junit_path=None, html_path=None) -> None:
    """RESULT.json, JUnit and HTML staged in ``batch`` (renamed with the rest of the run); the
    result gains ``flip_implementation`` when it has none (judged_by)."""
    result = {**result, "flip_implementation": judged_by(result)}
    for path, flag, text in ((result_path, "--result", lambda: json.dumps(result, indent=1, allow_nan=False)),
                             (junit_path, "--junit", lambda: junit(result)),
                             (html_path, "--html", lambda: summary_html(result, result["out"], html_path))):
        if path:
            with open(batch.add(path, os.path.splitext(path)[1], flag), "w") as handle:
                handle.write(text())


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
