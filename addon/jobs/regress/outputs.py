"""What a run writes besides its pictures: RESULT.json, JUnit XML, the HTML summary."""
from __future__ import annotations

import html
import json
import os
from xml.sax.saxutils import escape, quoteattr

from ...metrics import flip_implementation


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
