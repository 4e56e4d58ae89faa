"""One report request (``report``, a hair file's or a .blend's scene) → the report folder."""
from __future__ import annotations

import os
import sys


def write_quality_report(args, scene) -> int:
    """Run the sweep with progress lines on stderr and write the report folder (with
    ``--calibrate``, its LoD thresholds as ``calibration.json`` too, for ``render
    --lod-thresholds``)."""
    from .quality_report import run_report
    from .report_page import write_report_folder

    def progress(line: str) -> None:
        print(f"report: {line}", file=sys.stderr, flush=True)
    report, images = run_report(scene, quick=args.quick, progress=progress)
    write_report_folder(args.out, report, images, calibration=args.calibrate)
    found = report["calibration"]
    progress(f"LoD choice (a tier within mean FLIP {found['flip_margin']} of every strand's, and cheaper): "
             f"volume at or below {found['lod_volume_px']} px, strands from {found['lod_raster_px']} px, thinned "
             f"to {found['lod_strands_per_px']} strands across a pixel (defaults {found['defaults']['lod_volume_px']:g} / "
             f"{found['defaults']['lod_raster_px']:g} / {found['defaults']['lod_strands_per_px']:g})")
    oit = found["oit_technique"]
    sizes = "; ".join(f"{m['projected_px'] or 0:.0f} px: " + ", ".join(
        f"{name} FLIP {v['flip']:.4f} {v['wall_ms']:.0f} ms" for name, v in m.items() if isinstance(v, dict))
        for m in oit["measured"])
    progress(f"transparency: {oit['choice']} (the scene draws {oit['scene']}; a peer is chosen where it is within "
             f"mean FLIP {found['flip_margin']} of it and faster at every size swept): {sizes}")
    progress(f"wrote {os.path.join(args.out, 'index.html')}")
    return 0
