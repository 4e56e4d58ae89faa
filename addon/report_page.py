"""The quality report's files: ``report.json``, ``error_vs_time.png`` (error against wall time,
log time axis, one series per knob, the Pareto front drawn) and ``index.html`` (the table,
sortable by any column, each row's thumbnail beside the reference and its FLIP map). The plot
and the images need matplotlib, a report dependency (not part of the extension). Everything is
written into a staging folder and renamed into ``DIR`` at the end: a failed report leaves no
half page."""
from __future__ import annotations

import html
import json
import os
import shutil
import sys
import tempfile

import numpy as np

from .metrics import srgb_composite
from .quality_report import pareto
from .strands import HairError

THUMB_WIDTH = 320


def require_dependencies() -> None:
    """The report's two dependencies, checked before any work (Blender's own Python has
    neither unless installed into it)."""
    for module, package in (("flip_evaluator", "flip-evaluator"), ("matplotlib", "matplotlib")):
        try:
            __import__(module)
        except ImportError:
            raise HairError(f"a report needs the {package} package in this Python ({sys.executable}): "
                            f"pip install {package}") from None


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise HairError("the report's plot and images need matplotlib (pip install matplotlib)") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _thumbnail(rgb: np.ndarray) -> np.ndarray:
    step = max(int(np.ceil(rgb.shape[1] / THUMB_WIDTH)), 1)
    return np.ascontiguousarray(rgb[::step, ::step])


def _save_frame(plt, path: str, frame: np.ndarray) -> None:
    plt.imsave(path, np.clip(_thumbnail(srgb_composite(frame)), 0.0, 1.0))


def _save_flip(plt, path: str, errors: np.ndarray) -> None:
    plt.imsave(path, np.clip(_thumbnail(errors), 0.0, 1.0), cmap="magma", vmin=0.0, vmax=1.0)


def plot(plt, rows: list, path: str, budget: float = 0.1) -> None:
    """Left: every knob at the scene's camera, error against time, a series per knob (its
    own marker and colour) and the Pareto front of those rows (they share one reference).
    Right: the LoD paths over camera distance, FLIP against the projected size (each
    distance has its own reference), the calibration's FLIP budget drawn."""
    figure, (knobs, lod) = plt.subplots(1, 2, figsize=(14, 6), dpi=100, gridspec_kw={"width_ratios": [3, 2]})
    at_camera = [r for r in rows if r["distance"] is None]
    markers = "os^vD<>ph*"
    for i, knob in enumerate(dict.fromkeys(r["knob"] for r in at_camera)):
        series = [r for r in at_camera if r["knob"] == knob]
        knobs.scatter([max(r["wall_ms"], 1e-3) for r in series], [r["flip"] for r in series], label=knob, s=28,
                      marker=markers[i % len(markers)], color=plt.cm.tab20(i % 20))
    front = set(pareto(at_camera))
    best = sorted((r for r in at_camera if r["id"] in front), key=lambda r: r["wall_ms"])
    knobs.plot([max(r["wall_ms"], 1e-3) for r in best], [r["flip"] for r in best], "k--", lw=1, label="Pareto front")
    knobs.set_xscale("log")
    knobs.set_xlabel("wall time per frame (ms, log)")
    knobs.set_ylabel("mean FLIP against the reference")
    knobs.set_title("each knob alone, at the scene's camera")
    knobs.grid(True, which="both", alpha=0.3)
    knobs.legend(fontsize=7, ncol=2)
    for label, style in (("raster", "o-"), ("volume", "s-"), ("auto", "x:")):
        series = sorted((r for r in rows if r["knob"] == "lod" and r["label"] == label), key=lambda r: r["projected_px"])
        lod.plot([max(r["projected_px"], 1e-3) for r in series], [r["flip"] for r in series], style, label=label)
        for r in series:
            lod.annotate(f"{r['wall_ms']:.0f} ms", (max(r["projected_px"], 1e-3), r["flip"]), fontsize=6,
                         textcoords="offset points", xytext=(3, 3))
    lod.axhline(budget, color="grey", lw=1, ls="--", label=f"FLIP budget {budget:g}")
    lod.set_xscale("log")
    lod.set_xlabel("projected size of the hair (px, log)")
    lod.set_ylabel("mean FLIP against that distance's reference")
    lod.set_title("level of detail over camera distance")
    lod.grid(True, which="both", alpha=0.3)
    lod.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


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
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>Hair Preview report: {html.escape(report['scene'])}</title>
<style>body{{font:14px sans-serif;margin:1.5em}} table{{border-collapse:collapse}} td,th{{border:1px solid #ccc;padding:2px 6px}}
th{{cursor:pointer;background:#eee}} tr.front td{{background:#eef8ee}} img{{width:160px}}</style></head><body>
<h1>{html.escape(report['scene'])}: error against time</h1>
<p>{where}</p>
<p>Reference: {html.escape(ref['description'])} ({ref['wall_ms']} ms). One step short on each knob, mean FLIP: {html.escape(convergence)}.</p>
<p>{html.escape(report['metric'])}. Rows on the Pareto front are green; click a heading to sort.</p>
<h2>Left out by the frame graph (scene settings)</h2><ul>{left}</ul><p>Time that saved against forcing them: {saved}.</p>
<p><img src="img/reference.png" style="width:320px"> <img src="error_vs_time.png" style="width:640px"></p>
<table><thead><tr>{head}</tr></thead><tbody>
{chr(10).join(body)}
</tbody></table>{SORTER}</body></html>
"""


def check_report_folder(folder: str) -> None:
    """``folder`` may be made, or replaced when it holds an earlier report; anything else there
    (a file, a folder of other things) is refused, before any work."""
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise HairError("exists and is not a folder", folder)
    if os.path.isdir(folder) and os.listdir(folder) and not os.path.isfile(os.path.join(folder, "report.json")):
        raise HairError("exists and holds no earlier report (report.json): choose an empty or new folder", folder)
    parent = os.path.dirname(os.path.abspath(folder)) or "."
    if not os.access(parent, os.W_OK | os.X_OK):
        raise HairError("its parent folder is not writable", folder)


def write_report_folder(folder: str, report: dict, images: dict, calibration: bool = False) -> None:
    """report.json, error_vs_time.png, index.html and img/ into ``folder`` (made, or an earlier
    report replaced); ``calibration``: calibration.json too (the LoD thresholds found)."""
    check_report_folder(folder)
    plt = _pyplot()
    parent = os.path.dirname(os.path.abspath(folder)) or "."
    staging = tempfile.mkdtemp(prefix=".report-", dir=parent)
    try:
        os.makedirs(os.path.join(staging, "img"))
        _save_frame(plt, os.path.join(staging, "img", "reference.png"), images["reference"])
        for row in report["rows"]:
            frame, errors, reference = images[row["id"]]
            _save_frame(plt, os.path.join(staging, "img", f"{row['id']}.png"), frame)
            _save_frame(plt, os.path.join(staging, "img", f"{row['id']}_ref.png"), reference)
            _save_flip(plt, os.path.join(staging, "img", f"{row['id']}_flip.png"), errors)
        plot(plt, report["rows"], os.path.join(staging, "error_vs_time.png"), report["calibration"]["flip_budget"])
        with open(os.path.join(staging, "report.json"), "w") as handle:
            json.dump(report, handle, indent=1, allow_nan=False)
        with open(os.path.join(staging, "index.html"), "w") as handle:
            handle.write(page(report))
        if calibration:
            with open(os.path.join(staging, "calibration.json"), "w") as handle:
                json.dump(report["calibration"], handle, indent=1, allow_nan=False)
        os.chmod(staging, 0o777 & ~_umask())     # mkdtemp's 0700 -> what a plain mkdir gives
        if os.path.isdir(folder):
            shutil.rmtree(folder)
        os.replace(staging, folder)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def _umask() -> int:
    mask = os.umask(0o22)
    os.umask(mask)
    return mask
