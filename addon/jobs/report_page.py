"""The quality report's files: ``report.json``, ``error_vs_time.svg`` (error against wall time,
log time axis, one series per knob, the Pareto front drawn; ``svg_plot``) and ``index.html``
(the table, sortable by any column, each row's thumbnail beside the reference and its FLIP
map, PNGs from ``png_file``). Nothing beyond numpy: it runs in Blender's own Python. Everything
is written into a staging folder and renamed into ``DIR`` at the end: a failed report leaves
no half page."""
from __future__ import annotations

import contextlib
import html
import json
import os
import re
import shutil
import stat
import tempfile

import numpy as np

from ..files.atomic_write import check_folder_for, sticky_blocks
from ..files.safe_input import kind_of, read_json
from . import svg_plot
from ..metrics import srgb_composite
from .png_file import error_colours, png_bytes
from .quality_report import pareto
from ..strands import HairError

THUMB_WIDTH = 320


def _thumbnail(rgb: np.ndarray) -> np.ndarray:
    step = max(int(np.ceil(rgb.shape[1] / THUMB_WIDTH)), 1)
    return np.ascontiguousarray(rgb[::step, ::step])


def _write(path: str, data: bytes) -> None:
    with open(path, "wb") as handle:
        handle.write(data)


def _save_frame(path: str, frame: np.ndarray) -> None:
    _write(path, png_bytes(_thumbnail(srgb_composite(frame))))


def _save_flip(path: str, errors: np.ndarray) -> None:
    _write(path, png_bytes(error_colours(_thumbnail(errors))))


def plot(rows: list, margin: float = 0.02) -> str:
    """The SVG of error against time. Left: every knob at the scene's camera, a series per
    knob (its own marker and colour) and the Pareto front of those rows (they share one
    reference), wall time on a log axis. Right: the LoD paths over camera distance, FLIP
    against the projected size (each distance has its own reference), every strand's FLIP plus
    the calibration's margin drawn as the line a cheaper tier must stay under. Rows with a
    value that is not a finite number are left out."""
    at_camera = [r for r in rows if r["distance"] is None]
    knobs = []
    for i, knob in enumerate(dict.fromkeys(r["knob"] for r in at_camera)):
        points = tuple((r["wall_ms"], r["flip"]) for r in at_camera if r["knob"] == knob)
        knobs.append(svg_plot.Series(str(knob), points, svg_plot.TAB20[i % 20], svg_plot.MARKERS[i % 10]))
    timed = [r for r in at_camera if svg_plot.usable(r["wall_ms"], log=True) and svg_plot.usable(r["flip"])]
    front = set(pareto(timed))
    best = sorted((r for r in timed if r["id"] in front), key=lambda r: r["wall_ms"])
    knobs.append(svg_plot.Series("Pareto front", tuple((r["wall_ms"], r["flip"]) for r in best), "#000000",
                                 marker="", line="dashed"))
    paths = []
    thinned = sorted({r["label"] for r in rows if r["knob"] == "lod" and r["label"].startswith("thinned")})
    styles = [("raster", "o", "solid"), *((label, "^", "solid") for label in thinned), ("volume", "s", "solid"),
              ("auto", "x", "dotted")]
    for i, (label, mark, line) in enumerate(styles):
        series = sorted((r for r in rows if r["knob"] == "lod" and r["label"] == label
                         and svg_plot.usable(r["projected_px"], log=True)), key=lambda r: r["projected_px"])
        notes = tuple((r["projected_px"], r["flip"], f"{r['wall_ms']:.0f} ms") for r in series
                      if svg_plot.usable(r["wall_ms"]))
        paths.append(svg_plot.Series(label, tuple((r["projected_px"], r["flip"]) for r in series),
                                     svg_plot.TAB10[i % 10], mark, line, notes))
        if label == "raster" and svg_plot.usable(margin):
            paths.append(svg_plot.Series(f"every strand + {margin:g}", tuple(
                (x, y + margin) for x, y in paths[-1].points if svg_plot.usable(y)), "#000000", "", "dashed"))
    left = svg_plot.Panel("each knob alone, at the scene's camera", "wall time per frame (ms, log)",
                          "mean FLIP against the reference", tuple(knobs), xlog=True)
    right = svg_plot.Panel("level of detail over camera distance", "projected size of the hair (px, log)",
                           "mean FLIP against that distance's reference", tuple(paths), xlog=True)
    return svg_plot.figure([left, right], widths=(3, 2))


COLUMNS = (("knob", "knob"), ("label", "value"), ("distance", "radii"), ("lod", "LoD"), ("mode", "mode"),
           ("wall_ms", "wall ms"), ("gpu_ms", "GPU ms"), ("flip", "mean FLIP"), ("flip_above", "FLIP > 0.1"),
           ("rmse", "RMSE"), ("psnr", "PSNR dB"))

SORTER = """<script>
document.querySelectorAll('th').forEach((th, col) => th.addEventListener('click', () => {
  const body = th.closest('table').tBodies[0], rows = Array.from(body.rows);
  const dir = th.dataset.dir = th.dataset.dir === 'asc' ? 'desc' : 'asc';
  const key = r => { const t = r.cells[col].textContent, n = parseFloat(t); return isNaN(n) ? t : n; };
  rows.sort((a, b) => (key(a) > key(b) ? 1 : key(a) < key(b) ? -1 : 0) * (dir === 'asc' ? 1 : -1));
  rows.forEach(r => body.appendChild(r));
}));
</script>"""


def page(report: dict) -> str:
    front = set(pareto([r for r in report["rows"] if r["distance"] is None]))
    head = "".join(f"<th>{html.escape(title)}</th>" for _, title in COLUMNS) + \
        "<th>frame</th><th>reference</th><th>FLIP map</th>"
    body = []
    for row in report["rows"]:
        cells = "".join(f"<td>{html.escape(str(row[key] if not isinstance(row[key], list) else '+'.join(row[key])))}"
                        f"</td>" for key, _ in COLUMNS)
        mark = ' class="front"' if row["id"] in front else ""
        images = "".join(f"<td><img src=\"img/{row['id']}{suffix}.png\"></td>" for suffix in ("", "_ref", "_flip"))
        body.append(f"<tr{mark}>{cells}{images}</tr>")
    rule = report["left_out"]
    left = "".join(f"<li>{html.escape(p['pass'])}: {html.escape(p['reason'])}</li>" for p in rule["passes"])
    saved = "; ".join(f"{html.escape(k)} forced: +{v['saved_wall_ms']} ms wall, +{v['saved_gpu_ms']} ms GPU"
                      for k, v in rule["saved"].items())
    ref = report["reference"]
    convergence = ", ".join(f"{k} {v['flip']}" for k, v in ref["convergence"].items())
    where = html.escape(f"{report['renderer']} · {report['machine']['system']} {report['machine']['machine']} · "
                        f"{report['date']} · {report['size'][0]}x{report['size'][1]}")
    flip = report.get("flip_implementation")
    by = f" FLIP by {html.escape(str(flip))}." if flip else ""
    meshes = ", ".join(f"{html.escape(m['name'])} ({m['triangles']} triangles)" for m in report.get("meshes", ()))
    meshes = (f"Meshes drawn with the hair: {meshes} (the errors count the hair's projected bounds)." if meshes
              else "No meshes: the hair alone.")
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>Hair Preview report: {html.escape(report['scene'])}</title>
<style>body{{font:14px sans-serif;margin:1.5em}} table{{border-collapse:collapse}} td,th{{border:1px solid #ccc;padding:2px 6px}}
th{{cursor:pointer;background:#eee}} tr.front td{{background:#eef8ee}} img{{width:160px}}</style></head><body>
<h1>{html.escape(report['scene'])}: error against time</h1>
<p>{where}</p>
<p>{meshes}</p>
<p>Reference: {html.escape(ref['description'])} ({ref['wall_ms']} ms). One step short on each knob, mean FLIP: {html.escape(convergence)}.</p>
<p>{html.escape(report['metric'])}.{by} Rows on the Pareto front are green; click a heading to sort.</p>
<h2>Left out by the frame graph (scene settings)</h2><ul>{left}</ul><p>Time that saved against forcing them: {saved}.</p>
<p><img src="img/reference.png" style="width:320px"> <img src="error_vs_time.svg" style="width:960px;max-width:100%"></p>
<table><thead><tr>{head}</tr></thead><tbody>
{chr(10).join(body)}
</tbody></table>{SORTER}</body></html>
"""


REPORT_FILES = ("report.json", "error_vs_time.svg", "index.html", "calibration.json")
IMAGE_FOLDER = "img"
IMAGE_SUFFIXES = ("", "_ref", "_flip")
MAX_REPORT_JSON_BYTES = 64 << 20     # an earlier report.json: a few hundred rows


def _refuse_entry(folder: str, name: str, what: str):
    raise HairError(f"holds {name!r}, {what}: a report replaces only a folder of an earlier report's own "
                    f"files; choose an empty or new folder", folder)


def _plain_entry(folder: str, name: str, want_dir: bool) -> None:
    """``folder/name`` is a regular file (``want_dir``: a real folder), never a link."""
    try:
        mode = os.lstat(os.path.join(folder, name)).st_mode
    except OSError as exc:
        raise HairError(f"cannot read {name!r} in it ({exc.strerror})", folder) from None
    if stat.S_ISLNK(mode):
        _refuse_entry(folder, name, "a symbolic link")
    if want_dir and not stat.S_ISDIR(mode):
        _refuse_entry(folder, name, "not the folder a report keeps its pictures in")
    if not want_dir and not stat.S_ISREG(mode):
        _refuse_entry(folder, name, f"{kind_of(mode)} where a report writes a file")


def _listing(folder: str) -> list:
    try:
        return sorted(os.listdir(folder))
    except OSError as exc:
        raise HairError(f"cannot read the folder ({exc.strerror})", folder) from None


def _earlier_report(folder: str) -> None:
    """Refuse ``folder`` unless it holds nothing but an earlier report's own files: the names in
    REPORT_FILES (report.json among them, a report's), and img/ with only the pictures its rows name."""
    entries = _listing(folder)
    if not entries:
        return
    if "report.json" not in entries:
        raise HairError("exists and holds no earlier report (report.json): choose an empty or new folder", folder)
    for name in entries:
        if name not in REPORT_FILES + (IMAGE_FOLDER,):
            _refuse_entry(folder, name, "which no report writes")
        _plain_entry(folder, name, name == IMAGE_FOLDER)
    earlier = read_json(os.path.join(folder, "report.json"), "a report's report.json", MAX_REPORT_JSON_BYTES)
    rows = earlier.get("rows") if isinstance(earlier, dict) else None
    ids = [row.get("id") for row in rows] if isinstance(rows, list) and all(isinstance(r, dict) for r in rows) else None
    if not ids or not all(isinstance(i, str) and re.fullmatch(r"[A-Za-z0-9_.-]{1,64}", i) for i in ids) \
            or not all(isinstance(earlier.get(k), str) for k in ("scene", "date")):
        raise HairError("holds a report.json that is not a report's (no scene, date and rows with ids): "
                        "a report replaces only an earlier report; choose an empty or new folder", folder)
    if IMAGE_FOLDER in entries:
        images = os.path.join(folder, IMAGE_FOLDER)
        known = {"reference.png"} | {f"{i}{suffix}.png" for i in ids for suffix in IMAGE_SUFFIXES}
        for name in _listing(images):
            if name not in known:
                _refuse_entry(images, name, "which the earlier report's rows do not name")
            _plain_entry(images, name, False)
        _removable(images)
    _removable(folder)


def _removable(folder: str) -> None:
    if not os.access(folder, os.W_OK | os.X_OK):
        raise HairError("cannot be replaced (it is not writable: its files could not be removed)", folder)


def check_report_folder(folder: str) -> str:
    """``folder`` may be made, or replaced when it holds nothing but an earlier report's own
    files (``_earlier_report``); a link (even to a report), a file, or a folder of anything else
    is refused, before any work. Returns the path to use (trailing slashes dropped: a link
    given as LINK/ is still the link)."""
    if not folder:
        raise HairError("the output folder path is empty", "--out")
    path = folder.rstrip("/" + (os.altsep or "") + os.sep) or folder
    name = os.path.basename(path)
    if name in ("", ".", ".."):
        raise HairError("names no folder a report can replace; give the report a folder of its own", folder)
    parent = os.path.dirname(os.path.abspath(path))
    check_folder_for(parent, name, folder, "its parent folder does not exist", "its parent is not a folder", "folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise HairError("its parent folder is not writable", folder)
    try:   # what access() cannot tell (a read-only or immutable folder; root): make and remove one
        os.rmdir(tempfile.mkdtemp(prefix=".report-", dir=parent))
    except OSError as exc:
        raise HairError(f"cannot write here ({exc.strerror})", folder) from None
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        return path
    except OSError as exc:
        raise HairError(f"cannot read ({exc.strerror})", folder) from None
    if stat.S_ISLNK(info.st_mode):
        raise HairError("is a symbolic link: a report replaces only a real folder, never through a link "
                        "(give the folder itself, or a new name)", folder)
    if not stat.S_ISDIR(info.st_mode):
        raise HairError(f"exists and is {kind_of(info.st_mode) if not stat.S_ISREG(info.st_mode) else 'a file'},"
                        f" not a folder", folder)
    _earlier_report(path)
    if sticky_blocks(parent, info):
        raise HairError("belongs to another user in a sticky shared folder and cannot be replaced; "
                        "choose another name", folder)
    return path


def write_report_folder(folder: str, report: dict, images: dict, calibration: bool = False) -> None:
    """report.json, error_vs_time.svg, index.html and img/ into ``folder`` (made, or an earlier
    report replaced); ``calibration``: calibration.json too (the LoD thresholds found). Written
    into a staging folder beside it and renamed at the end; the earlier report is moved aside
    first and put back should the rename fail, so a failed or interrupted run leaves the
    folder as it was and no folder of its own."""
    path = check_report_folder(folder)
    parent = os.path.dirname(os.path.abspath(path))
    try:
        staging = tempfile.mkdtemp(prefix=".report-", dir=parent)
    except OSError as exc:
        raise HairError(f"cannot write here ({exc.strerror})", folder) from None
    earlier = None
    try:
        try:
            _write_staging(staging, report, images, calibration)
            os.chmod(staging, 0o777 & ~_umask())     # mkdtemp's 0700 -> what a plain mkdir gives
            check_report_folder(path)                # again: it may have changed during the sweep
            if os.path.lexists(path):
                earlier = staging + ".old"
                os.rename(path, earlier)             # a real folder (checked): renamed, not followed
            os.rename(staging, path)
        except OSError as exc:
            raise HairError(f"cannot write the report ({exc.strerror})", folder) from None
    except BaseException:
        if earlier is not None and os.path.isdir(earlier) and not os.path.lexists(path):
            with contextlib.suppress(OSError):
                os.rename(earlier, path)
        shutil.rmtree(staging, ignore_errors=True)
        raise
    if earlier is not None:
        try:
            shutil.rmtree(earlier, ignore_errors=True)
        except BaseException:                        # interrupted: finish it, then stop
            shutil.rmtree(earlier, ignore_errors=True)
            raise


def _write_staging(staging: str, report: dict, images: dict, calibration: bool) -> None:
    os.makedirs(os.path.join(staging, IMAGE_FOLDER))
    _save_frame(os.path.join(staging, IMAGE_FOLDER, "reference.png"), images["reference"])
    for row in report["rows"]:
        frame, errors, reference = images[row["id"]]
        _save_frame(os.path.join(staging, IMAGE_FOLDER, f"{row['id']}.png"), frame)
        _save_frame(os.path.join(staging, IMAGE_FOLDER, f"{row['id']}_ref.png"), reference)
        _save_flip(os.path.join(staging, IMAGE_FOLDER, f"{row['id']}_flip.png"), errors)
    with open(os.path.join(staging, "error_vs_time.svg"), "w", encoding="utf-8") as handle:
        handle.write(plot(report["rows"], report["calibration"]["flip_margin"]))
    with open(os.path.join(staging, "report.json"), "w") as handle:
        json.dump(report, handle, indent=1, allow_nan=False)
    with open(os.path.join(staging, "index.html"), "w") as handle:
        handle.write(page(report))
    if calibration:
        with open(os.path.join(staging, "calibration.json"), "w") as handle:
            json.dump(report["calibration"], handle, indent=1, allow_nan=False)


def _umask() -> int:
    mask = os.umask(0o22)
    os.umask(mask)
    return mask
