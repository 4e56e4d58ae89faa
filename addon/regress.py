"""Regression renders for pipelines (``hair_preview regress`` / ``regress-merge``), the part
without bpy: the shots of a run (frame x camera, sorted, so shards are deterministic slices),
the baselines (one EXR per shot and ``baseline.json`` saying what rendered them), the
verdict per shot (addon.metrics: mean FLIP, and the share of pixels above a FLIP level), and
what a run writes -- RESULT.json, JUnit XML, an HTML summary with thumbnails, failures first,
and per failure its FLIP map and a side-by-side (baseline | new | error). Both results name the
FLIP that judged (``flip_implementation``: flip-evaluator or the numpy one, addon.metrics).

A run renders through blender/cli_verbs.regress_blend; shards run anywhere and
``merge`` joins their RESULT.json files into the one summary a single run would give."""
from __future__ import annotations

import html
import json
import math
import os
import re
from dataclasses import dataclass
from xml.sax.saxutils import escape, quoteattr

import numpy as np
import OpenEXR

from ..exporters.atomic_write import check_target, staged_outputs
from . import exr_child
from .metrics import flip_implementation, image_error, srgb_composite
from .png_file import error_colours, png_bytes
from .strands import HairError

META = "baseline.json"
RESULT_VERSION = 1
THUMB_WIDTH = 240
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]")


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


def parse_frames(ranges, singles, default: tuple) -> list:
    """Frames from ``--frames A..B`` (each) and ``--frame N`` (each), sorted and unique; the
    scene's own range (``default``) when neither is given."""
    frames = set(int(f) for f in singles or ())
    for text in ranges or ():
        match = re.fullmatch(r"\s*(-?\d+)\s*\.\.\s*(-?\d+)\s*", text)
        if not match or int(match.group(1)) > int(match.group(2)):
            raise HairError(f"expected A..B with A <= B, got {text!r}", "--frames")
        a, b = int(match.group(1)), int(match.group(2))
        if b - a > 100_000:
            raise HairError(f"{b - a + 1} frames is more than a run's 100001", "--frames")
        frames.update(range(a, b + 1))
    if not frames:
        frames.update(range(int(default[0]), int(default[1]) + 1))
    return sorted(frames)


def parse_shard(text: str | None) -> tuple:
    if text is None:
        return 1, 1
    match = re.fullmatch(r"\s*(\d+)\s*/\s*(\d+)\s*", text)
    if not match or not 1 <= int(match.group(1)) <= int(match.group(2)):
        raise HairError(f"expected I/N with 1 <= I <= N, got {text!r}", "--shard")
    return int(match.group(1)), int(match.group(2))


def plan(frames: list, cameras: list) -> list:
    """Every (camera, frame) shot, sorted: the order shards slice and summaries list."""
    shots = sorted(Shot(c, f) for c in dict.fromkeys(cameras) for f in frames)
    names = {}
    for shot in shots:
        other = names.setdefault(shot.name, shot)
        if other != shot:
            raise HairError(f"cameras {other.camera!r} and {shot.camera!r} give the same file name {shot.name!r}",
                            "--camera")
    return shots


def shard(shots: list, index: int, count: int) -> list:
    """The ``index``-th (from 1) of ``count`` slices: every count-th shot from index - 1."""
    return shots[index - 1::count]


# -- baselines -------------------------------------------------------------------------------
def baseline_path(folder: str, shot: Shot) -> str:
    return os.path.join(folder, shot.name + ".exr")


def read_meta(folder: str) -> dict:
    path = os.path.join(folder, META)
    try:
        with open(path) as handle:
            meta = json.load(handle)
    except FileNotFoundError:
        return {}
    except (OSError, ValueError) as exc:
        raise HairError(f"not a baseline description ({exc})", path) from None
    if not isinstance(meta, dict):
        raise HairError("not a baseline description (expected an object)", path)
    return meta


def missing_baselines(folder: str, shots: list) -> list:
    return [baseline_path(folder, s) for s in shots if not os.path.isfile(baseline_path(folder, s))]


def check_tier(meta: dict, tier: str, renderer: str, folder: str, allow: bool) -> None:
    """Baselines rendered at another GL tier differ by design (no linked lists at 3.3): a
    comparison across tiers is refused unless asked for."""
    theirs = meta.get("tier")
    if theirs and theirs != tier and not allow:
        raise HairError(f"the baselines were rendered at GL tier {theirs} ({meta.get('renderer', '?')}), this run "
                        f"is tier {tier} ({renderer}); compare across tiers with --allow-tier-change", folder)


def read_baseline(folder: str, shot: Shot) -> np.ndarray:
    path = baseline_path(folder, shot)
    try:
        if exr_child.wanted():
            channels = exr_child.read(path)
        else:
            with OpenEXR.File(path) as exr:
                channels = {name: np.array(ch.pixels) for name, ch in exr.channels().items()}
    except HairError:
        raise
    except Exception as exc:  # noqa: BLE001 - OpenEXR raises bare RuntimeErrors: name the file
        raise HairError(f"not a readable baseline EXR ({exc})", path) from None
    if "RGBA" in channels and channels["RGBA"].ndim == 3:
        rgba = channels["RGBA"]
    elif all(c in channels for c in "RGBA"):
        rgba = np.stack([channels[c] for c in "RGBA"], axis=-1)
    else:
        raise HairError("a baseline needs R, G, B and A channels", path)
    rgba = np.asarray(rgba, np.float32)
    if not np.isfinite(rgba).all():
        raise HairError("the baseline holds non-finite pixels", path)
    return rgba


class BaselineWriter:
    """``--update``: every shot's EXR and baseline.json staged beside the old ones and
    renamed only when all are written (an interrupted update leaves the old baselines)."""

    def __init__(self, folder: str, batch):
        self.folder, self.batch = folder, batch
        os.makedirs(folder, exist_ok=True)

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
    files = {"thumbnail": os.path.join("thumbs", shot.name + ".png")}
    shown = srgb_composite(image)
    pictures = [(files["thumbnail"], thumbnail(shown))]
    if errors is not None:
        files["flip_map"] = os.path.join("failures", shot.name + "_flip.png")
        files["side_by_side"] = os.path.join("failures", shot.name + "_side.png")
        pictures += [(files["flip_map"], error_colours(errors)),
                     (files["side_by_side"],
                      np.concatenate([srgb_composite(baseline), shown, error_colours(errors)], axis=1))]
    for rel, picture in pictures:
        path = os.path.join(out, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(batch.add(path, ".png", "--out"), "wb") as handle:
            handle.write(png_bytes(picture))
    return files


# -- results ---------------------------------------------------------------------------------
def exit_status(result: dict) -> int:
    return 0 if all(r["passed"] for r in result["shots"]) else 1


def merge(results: list, paths: list) -> dict:
    """One result from shard results: the same baselines, thresholds, tier and shard count,
    each shard once; the shots in plan order."""
    if not results:
        raise HairError("no results to merge", "RESULT")
    first = results[0]
    keys = ("baseline", "thresholds", "tier", "scene")
    count = first["shard"][1]
    seen = {}
    for result, path in zip(results, paths):
        if result.get("version") != RESULT_VERSION:
            raise HairError("not a regress result (version)", path)
        for key in keys:
            if result.get(key) != first.get(key):
                raise HairError(f"its {key} differs from {paths[0]}'s; results of one run merge", path)
        index, n = result["shard"]
        if n != count:
            raise HairError(f"shard {index}/{n} of another split than {paths[0]}'s /{count}", path)
        if index in seen:
            raise HairError(f"shard {index}/{n} again (also {seen[index]})", path)
        seen[index] = path
    lost = sorted(set(range(1, count + 1)) - set(seen))
    if lost:
        raise HairError(f"missing shard(s) {', '.join(f'{i}/{count}' for i in lost)}", paths[0])
    shots = sorted((s for r in results for s in r["shots"]), key=lambda s: (s["camera"], s["frame"]))
    return {**{k: first.get(k) for k in ("version", "scene", "baseline", "thresholds", "tier", "renderer",
                                         "out")},
            "flip_implementation": merged_flip(results), "shard": [1, 1], "merged_from": list(paths),
            "shots": shots, "seconds": round(sum(r.get("seconds", 0.0) for r in results), 3)}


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
    base = os.path.relpath(out, os.path.dirname(os.path.abspath(page_path)) or ".")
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
    try:
        with open(path) as handle:
            result = json.load(handle)
    except (OSError, ValueError) as exc:
        raise HairError(f"not a regress result ({exc})", path) from None
    if not isinstance(result, dict) or not isinstance(result.get("shots"), list) or "shard" not in result:
        raise HairError("not a regress result", path)
    return result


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
