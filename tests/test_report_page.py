"""The quality report's page, plot and images from a made-up report: SVG and PNG written by
our own code, nothing from matplotlib (Blender's Python has none)."""
import importlib
import json
import math
import struct
import sys
import xml.etree.ElementTree as ET
import zlib

import numpy as np

SVG = "{http://www.w3.org/2000/svg}"
NAN, INF = float("nan"), float("inf")


def _row(id_, knob, wall_ms, flip, distance=None, label="v", projected_px=500.0):
    return {"id": id_, "knob": knob, "label": label, "distance": distance, "lod": ["raster"], "mode": "full",
            "wall_ms": wall_ms, "gpu_ms": 1.0, "flip": flip, "flip_above": 0.0, "rmse": 0.01,
            "psnr": 40.0, "projected_px": projected_px, "config": {}}


def _rows():
    rows = [_row("d", "default", 10.0, 0.2), _row("a1", "a<b&c", 1.0, 0.1), _row("a2", "a<b&c", 100.0, 0.05)]
    for distance, px, ms in ((3.0, 900.0, 40.0), (12.0, 225.0, 15.0)):
        rows += [_row(f"{label}{distance:g}", "lod", ms * (2 if label == "raster" else 1), flip, distance, label, px)
                 for label, flip in (("raster", 0.01), ("volume", 0.2 if px > 500 else 0.05), ("auto", 0.03))]
    return rows


def _report(rows, **extra):
    return {"scene": "groom <1>.hair", "rows": rows, "renderer": "test", "date": "2025-01-01",
            "machine": {"system": "Linux", "machine": "x86_64"}, "size": [700, 30], "metric": "mean FLIP",
            "reference": {"description": "4x4 supersampled", "wall_ms": 9.0,
                          "convergence": {"pcf_radius": {"flip": 0.01}}},
            "left_out": {"passes": [{"pass": "ambient_occlusion", "reason": "off"}],
                         "saved": {"keep_outputs": {"saved_wall_ms": 1.0, "saved_gpu_ms": 0.5}}},
            "calibration": {"flip_margin": 0.02, "lod_volume_px": 225.0}, **extra}


def _png_size(data: bytes) -> tuple:
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def _png_pixels(data: bytes, channels: int = 3) -> np.ndarray:
    w, h = _png_size(data)
    raw = zlib.decompress(data[data.index(b"IDAT") + 4:data.index(b"IEND") - 8])
    return np.frombuffer(raw, np.uint8).reshape(h, 1 + w * channels)[:, 1:].reshape(h, w, channels)


def _fresh_report_page(monkeypatch):
    """report_page imported anew with matplotlib and flip_evaluator unimportable."""
    for name in ("matplotlib", "matplotlib.pyplot", "flip_evaluator"):
        monkeypatch.setitem(sys.modules, name, None)
    for name in ("hair_preview.addon.jobs.report_page", "hair_preview.addon.jobs.svg_plot", "hair_preview.addon.jobs.png_file"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    return importlib.import_module("hair_preview.addon.jobs.report_page")


def test_the_report_folder_is_written_without_matplotlib(tmp_path, monkeypatch):
    report_page = _fresh_report_page(monkeypatch)
    from hair_preview.addon.jobs.png_file import error_colours
    rng = np.random.default_rng(0)
    frame = rng.random((30, 700, 4)).astype(np.float32)
    errors = np.zeros((30, 700), np.float32)
    errors[:, 350:] = 1.0
    rows = _rows()
    images = {"reference": frame, **{r["id"]: (frame, errors, frame) for r in rows}}
    out = tmp_path / "rep"
    report_page.write_report_folder(str(out), _report(rows, flip_implementation="numpy FLIP"), images,
                                    calibration=True)
    assert sorted(p.name for p in out.iterdir()) == ["calibration.json", "error_vs_time.svg", "img", "index.html",
                                                      "report.json"]
    assert json.loads((out / "report.json").read_text())["rows"] == rows
    ET.fromstring((out / "error_vs_time.svg").read_text())
    for row in rows:
        for suffix in ("", "_ref", "_flip"):
            assert _png_size((out / "img" / f"{row['id']}{suffix}.png").read_bytes()) == (234, 10)  # every 3rd
    assert _png_size((out / "img" / "reference.png").read_bytes()) == (234, 10)
    flip = _png_pixels((out / "img" / "d_flip.png").read_bytes())
    assert (flip[:, 0] == 0).all()                                       # no error: black
    np.testing.assert_array_equal(flip[:, -1], np.round(error_colours(np.ones(10)) * 255))
    page = (out / "index.html").read_text()
    assert '<img src="error_vs_time.svg"' in page and "FLIP by numpy FLIP." in page
    assert "groom &lt;1&gt;.hair" in page and page.count("<tr") == len(rows) + 1
    assert "matplotlib" not in sys.modules or sys.modules["matplotlib"] is None


def test_the_page_names_the_flip_implementation_only_when_the_report_has_one():
    from hair_preview.addon.jobs.report_page import page
    assert "FLIP by" not in page(_report(_rows()))
    assert "FLIP by flip-evaluator &lt;1.6&gt;." in page(_report(_rows(), flip_implementation="flip-evaluator <1.6>"))


def _centre(marker) -> tuple:
    if marker.tag == SVG + "circle":
        return float(marker.get("cx")), float(marker.get("cy"))
    corners = np.array([p.split(",") for p in marker.get("points").split()], float)
    return tuple(corners.mean(axis=0))


def _series(panel, shapes=("circle",)) -> dict:
    """{label: [(x, y), ...]} of the centres of a panel's markers of ``shapes``, by each series
    group's <title>."""
    return {g.find(SVG + "title").text: [_centre(m) for m in g if m.tag in [SVG + s for s in shapes]]
            for g in panel.iter(SVG + "g") if g.get("class") == "series"}


def test_the_plot_draws_each_knob_the_front_and_the_lod_paths():
    from hair_preview.addon.jobs import svg_plot
    from hair_preview.addon.jobs.report_page import plot
    rows = _rows()
    text = plot(rows, 0.02)
    root = ET.fromstring(text)
    assert root.tag == SVG + "svg"
    knobs, lod = [g for g in root if g.get("class") == "panel"]
    words = [t.text for t in root.iter(SVG + "text")]
    for label in ("each knob alone, at the scene's camera", "wall time per frame (ms, log)",
                  "mean FLIP against the reference", "level of detail over camera distance",
                  "projected size of the hair (px, log)", "mean FLIP against that distance's reference",
                  "default", "a<b&c", "Pareto front", "raster", "volume", "auto", "every strand + 0.02", "80 ms", "15 ms"):
        assert label in words, label
    assert "a&lt;b&amp;c" in text                                       # escaped in the file, whole when parsed
    assert set(_series(knobs)) == {"default", "a<b&c", "Pareto front"}
    assert set(_series(lod)) == {"raster", "volume", "auto", "every strand + 0.02"}
    margin = next(g for g in lod.iter(SVG + "g") if g.get("class") == "series"
                  and g.find(SVG + "title").text == "every strand + 0.02")
    assert margin.find(SVG + "polyline").get("stroke-dasharray"), "the margin line is dashed"
    assert len(_series(lod)["raster"]) == 2 and not _series(lod)["volume"]        # squares, not circles
    front = next(g for g in knobs.iter(SVG + "g") if g.get("class") == "series"
                 and g.find(SVG + "title").text == "Pareto front")
    assert front.find(SVG + "polyline").get("stroke-dasharray")

    # the point (10 ms, FLIP 0.2) where the axes map it: on the "10" decade's tick, at the y scale
    (cx, cy), = _series(knobs)["default"]
    tick = next(t for t in knobs.iter(SVG + "text") if t.get("class") == "xtick" and t.text == "10")
    assert cx == float(tick.get("x"))
    area = next(r for r in knobs.iter(SVG + "rect") if r.get("class") == "plot-area")
    top, bottom = float(area.get("y")), float(area.get("y")) + float(area.get("height"))
    at_camera = [r for r in rows if r["distance"] is None]
    lo, hi = svg_plot.data_range([r["flip"] for r in at_camera], log=False)
    assert abs(cy - svg_plot.Scale(lo, hi, bottom, top)(0.2)) <= 0.05
    assert [t.text for t in knobs.iter(SVG + "text") if t.get("class") == "xtick"] == ["1", "10", "100"]
    left, right = float(area.get("x")), float(area.get("x")) + float(area.get("width"))
    (x1, _), (x100, _) = _series(knobs, ("polygon",))["a<b&c"]                        # its squares
    assert left < x1 < cx < x100 < right and abs((x100 - cx) - (cx - x1)) <= 0.1        # log: equal decades


def test_a_plot_of_no_rows_or_of_nan_rows_is_valid_svg():
    from hair_preview.addon.jobs.report_page import plot
    empty = ET.fromstring(plot([], 0.1))
    assert len([g for g in empty if g.get("class") == "panel"]) == 2
    assert not [g for g in empty.iter(SVG + "g") if g.get("class") == "series"]
    rows = [_row("n", "default", NAN, 0.1), _row("i", "default", 5.0, INF), _row("z", "default", 0.0, 0.1),
            _row("ok", "default", 5.0, 0.2), _row("none", "default", None, None),
            _row("lodn", "lod", NAN, 0.2, 3.0, "raster", NAN), _row("lodz", "lod", NAN, 0.2, 3.0, "volume", 0.0),
            _row("lodi", "lod", 5.0, NAN, 3.0, "auto", 50.0)]
    for margin in (0.02, NAN):
        text = plot(rows, margin)
        root = ET.fromstring(text)
        assert "nan" not in text.lower() and "inf" not in text.lower()
        assert sum(len(p) for p in _series(root, ("circle", "polygon", "path")).values()) == 1   # (5 ms, 0.2)
    assert "every strand +" not in plot(rows, NAN)


def test_ticks_and_ranges():
    from hair_preview.addon.jobs.svg_plot import data_range, ticks
    assert ticks(3.0, 300.0, True)[0] == [10.0, 100.0] and 20.0 in ticks(3.0, 300.0, True)[1]
    assert ticks(110.0, 990.0, True)[0] == [200.0, 500.0]                 # under one decade: 2x and 5x
    assert ticks(1.5, 1.9, True)[0] == [1.5, 1.6, 1.7, 1.8, 1.9]          # narrower still: linear steps
    assert ticks(0.0, 0.3, False)[0] == [0.0, 0.1, 0.2, 0.3]
    assert len(ticks(1e-200, 1e200, True)[0]) <= 11
    assert data_range([], True) == (1.0, 10.0) and data_range([NAN, -1.0, 0.0], True) == (1.0, 10.0)
    lo, hi = data_range([4.0], False)
    assert lo < 4.0 < hi and all(map(math.isfinite, data_range([1e308, -1e308, 2.0], False)))
