"""The overlay's statistics panel, as lines from a frame report (no bpy): what each object
drew, each pass's time, and what went up to the GPU and came back per redraw."""
from __future__ import annotations

from typing import Optional


def object_tier(entry: dict) -> str:
    """'thinned 12% (shadows 100%)', 'strands', 'volume' or 'strands+volume band' for one report object."""
    tier = entry.get("tier", entry["lod"])
    if tier == "thinned":
        tier = f"thinned {entry['share']:.0%} (shadows {entry['shadow_share']:.0%})"
    return f"{tier}+volume band" if entry["lod"] == "blend" else tier


def stats_lines(report: Optional[dict]) -> list:
    """The stats panel's lines from a frame report."""
    if not report:
        return ["no frame drawn yet"]
    lines = [f"{report['path']}, tier {report['tier']}: {report['quality']} ({report['mode']})",
             f"{report['strands']:,} strands, {report['segments']:,} segments, {report['width']}x{report['height']}"]
    lines += [f"{o['name']}: {object_tier(o)}, {o['projected_px']:.0f} px, {o['gpu_state']}" for o in report["objects"]]
    lines += [f"{p['name']}{' ' + p['object'] if 'object' in p else ''}: {p['gpu_ms']:.2f} ms"
              for p in report["passes"] if p["ran"]]
    reused = " (composited again, not rendered)" if report.get("composited_again") else ""
    lines.append(f"GPU {report['total_gpu_ms']:.2f} ms, redraw {report['draw_ms']:.1f} ms{reused}")
    lines.append(f"uploaded {report['uploaded_bytes']:,} B, read back {report['read_back_bytes']:,} B")
    return lines
