"""The quality report (``hair_preview report``) and the image metrics it stands on."""
import json
import math
import os
from xml.etree import ElementTree

import numpy as np
import pytest

from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.metrics import composite, downsample, image_error
from hair_preview.addon.jobs.quality_report import knob_sweep, pareto
from hair_preview.addon.render.settings import Settings
from hair_preview.addon.formats import hair_format
from helpers import one_error_line, run_cli

ROW_KEYS = {"config", "lod", "tiers", "share", "distance", "gpu_ms", "wall_ms", "flip", "rmse", "psnr", "knob",
            "label", "id"}


@pytest.fixture(scope="module")
def small_hair(tmp_path_factory):
    path = tmp_path_factory.mktemp("report") / "groom.hair"
    hair_format.write(str(path), scalp_groom(300, 6, "wavy", seed=3))
    return path


@pytest.fixture(scope="module")
def quick_report(small_hair, tmp_path_factory):
    """A quick report from a Python where matplotlib does not import (as in Blender's)."""
    blocker = tmp_path_factory.mktemp("no_matplotlib")
    (blocker / "matplotlib").mkdir()
    (blocker / "matplotlib" / "__init__.py").write_text("raise ImportError('no matplotlib here')\n")
    path = os.pathsep.join(p for p in (str(blocker), os.environ.get("PYTHONPATH")) if p)
    out = tmp_path_factory.mktemp("quick") / "rep"
    res = run_cli("report", small_hair, "--out", out, "--quick", "--calibrate", "--width", 48, "--height", 32,
                  timeout=600, env={"PYTHONPATH": path})
    assert res.returncode == 0, res.stderr
    return out, res


def _finite_numbers(value):
    if isinstance(value, dict):
        return all(_finite_numbers(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite_numbers(v) for v in value)
    return not isinstance(value, float) or math.isfinite(value)


def test_quick_report_writes_the_table_the_plot_and_the_page(quick_report):
    out, res = quick_report
    report = json.loads((out / "report.json").read_text())
    assert {"machine", "renderer", "date", "reference", "rows", "scene"} <= set(report)
    assert "supersampled" in report["reference"]["description"]
    assert set(report["reference"]["convergence"]) == {"supersampling", "sorted_fragments", "shadow_map_size",
                                                       "pcf_radius"}
    rows = report["rows"]
    assert len(rows) == len(knob_sweep(Settings(), quick=True)) + 2 * 6    # + the LoD at two distances:
    #                      every strand, by ShortCut too, thinned at two rules, the volume and auto
    for row in rows:
        assert ROW_KEYS <= set(row), row
        assert 0.0 <= row["flip"] <= 1.0 and row["wall_ms"] > 0.0 and row["psnr"] > 0.0
        assert (out / "img" / f"{row['id']}.png").stat().st_size > 0
        assert (out / "img" / f"{row['id']}_flip.png").stat().st_size > 0
        assert (out / "img" / f"{row['id']}_ref.png").stat().st_size > 0
    assert _finite_numbers(report)
    assert {r["knob"] for r in rows} >= {"default", "oit_technique", "shadow_map_size", "lod", "navigation"}
    volume = [r for r in rows if r["knob"] == "lod" and r["label"] == "volume"]
    assert {r["distance"] for r in volume} == {3.0, 12.0} and all(r["lod"] == ["volume"] for r in volume)
    thinned = [r for r in rows if r["knob"] == "lod" and r["label"].startswith("thinned")]
    assert len(thinned) == 4 and all(r["tiers"] in (["thinned"], ["strands"]) for r in thinned)
    assert all(r["share"] == [1.0] for r in rows if r["label"] == "raster")
    plot = ElementTree.fromstring((out / "error_vs_time.svg").read_text())
    titles = {t.text for t in plot.iter("{http://www.w3.org/2000/svg}title")}
    assert {r["knob"] for r in rows if r["distance"] is None} | {"raster", "volume", "auto", "thinned 4/px",
                                                                "every strand + 0.02"} <= titles
    assert not (out / "error_vs_time.png").exists()
    for name in ("reference", rows[0]["id"] + "_flip"):
        assert (out / "img" / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page = (out / "index.html").read_text()
    assert page.count("<tr") == len(rows) + 1 and "img/reference.png" in page and "error_vs_time.svg" in page
    assert sum(line.startswith("report: [") for line in res.stderr.splitlines()) == len(rows)


def test_the_reference_scores_better_than_every_shortcut_on_its_own_frame(quick_report):
    out, _ = quick_report
    rows = json.loads((out / "report.json").read_text())["rows"]
    default = next(r for r in rows if r["knob"] == "default")
    no_aa = next(r for r in rows if r["knob"] == "coverage_aa")
    assert default["flip"] < no_aa["flip"]          # coverage AA is nearer the supersampled reference


def test_report_refuses_a_folder_of_other_things_and_a_file(small_hair, tmp_path):
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("keep me")
    one_error_line(run_cli("report", small_hair, "--out", busy, "--quick"), str(busy), "no earlier report")
    assert (busy / "notes.txt").read_text() == "keep me"
    a_file = tmp_path / "plain"
    a_file.write_text("x")
    one_error_line(run_cli("report", small_hair, "--out", a_file, "--quick"), str(a_file), "not a folder")
    one_error_line(run_cli("report", small_hair, "--out", tmp_path / "r", "--width", 99999), "--width")
    one_error_line(run_cli("report", small_hair, "--out", tmp_path / "r", "--follow", 3), "--follow", ".tfxproj")


def test_metrics_of_equal_and_different_frames():
    frame = np.zeros((64, 64, 4), np.float32)
    frame[16:48, 16:48] = (0.3, 0.2, 0.1, 1.0)
    same, errors = image_error(frame, frame.copy())
    assert same.mean_flip == 0.0 and same.rmse == 0.0 and same.psnr == 100.0 and same.share_above == 0.0
    assert errors.shape == (64, 64)
    other = frame.copy()
    other[16:32, 16:48] = 0.0                                # half the square gone: white shows
    error, errors = image_error(frame, other)
    assert 0.0 < error.mean_flip < 1.0 and 0.1 < error.share_above < 0.5
    assert error.rmse == pytest.approx(math.sqrt(np.mean((composite(frame) - composite(other)) ** 2)))
    assert error.psnr == pytest.approx(-10.0 * math.log10(error.rmse ** 2))
    assert errors[20:28, 20:44].min() > errors[56:, :].max()
    with pytest.raises(ValueError, match="shape"):
        image_error(frame, frame[:8])
    nan = frame.copy()
    nan[0, 0] = np.nan
    assert math.isfinite(image_error(frame, nan)[0].mean_flip)


def test_downsample_averages_the_premultiplied_colour():
    big = np.zeros((4, 6, 4), np.float32)
    big[:2, :2] = (1.0, 0.5, 0.0, 1.0)
    small = downsample(big, 2)
    assert small.shape == (2, 3, 4)
    np.testing.assert_allclose(small[0, 0], (1.0, 0.5, 0.0, 1.0))
    assert small[1:, :].sum() == 0.0 and small[0, 1:].sum() == 0.0


def test_pareto_front_keeps_what_nothing_beats_on_both():
    rows = [{"id": "a", "wall_ms": 10.0, "flip": 0.5}, {"id": "b", "wall_ms": 20.0, "flip": 0.2},
            {"id": "c", "wall_ms": 30.0, "flip": 0.3}, {"id": "d", "wall_ms": 5.0, "flip": 0.9},
            {"id": "e", "wall_ms": 40.0, "flip": 0.1}]
    assert pareto(rows) == ["d", "a", "b", "e"]


def test_report_of_a_blend_uses_its_camera_and_settings(tmp_path):
    blend = tmp_path / "small.blend"
    res = run_cli("demo-scene", blend, "--strands", 200, "--points", 6)
    assert res.returncode == 0, res.stderr
    out = tmp_path / "rep"
    res = run_cli("report", blend, "--out", out, "--quick", "--width", 40, "--height", 24, timeout=600)
    assert res.returncode == 0, res.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["scene"] == "small.blend" and report["size"] == [40, 24]
    assert all(r["lod"] for r in report["rows"]) and _finite_numbers(report)


def test_calibrate_writes_thresholds_that_render_reads(small_hair, quick_report, tmp_path):
    out, _ = quick_report
    report = json.loads((out / "report.json").read_text())
    found = report["calibration"]
    assert json.loads((out / "calibration.json").read_text()) == found
    oit = found["oit_technique"]
    assert oit["choice"] in ("lists", "shortcut") and [m["distance"] for m in oit["measured"]] == [None, 3.0, 12.0]
    rule = report["left_out"]
    assert set(rule["saved"]) == {"keep_outputs", "ambient_occlusion"}
    assert {p["pass"] for p in rule["passes"]} >= {"ambient_occlusion", "voxelize", "light_depth_maps"}
    assert all(p["reason"] for p in rule["passes"])
    assert len(found["measured"]) == 2 and found["flip_margin"] == 0.02
    assert found["defaults"] == {"lod_volume_px": Settings.lod_volume_px, "lod_raster_px": Settings.lod_raster_px,
                                 "lod_strands_per_px": Settings.lod_strands_per_px}
    assert all({"raster", "volume", "thinned 4/px", "thinned 16/px"} <= set(m["tiers"]) for m in found["measured"])
    thresholds = tmp_path / "calibration.json"
    thresholds.write_text(json.dumps({"lod_raster_px": 5000.0, "lod_volume_px": 4000.0}))
    rep = tmp_path / "r.json"
    res = run_cli("render", small_hair, "--out", tmp_path / "f.exr", "--report", rep, "--lod", "auto",
                  "--width", 48, "--height", 32, "--lod-thresholds", thresholds)
    assert res.returncode == 0, res.stderr
    assert json.loads(rep.read_text())["objects"][0]["lod"] == "volume"     # under 4000 px: the volume
    thresholds.write_text(json.dumps({"lod_raster_px": 10.0, "lod_volume_px": 20.0}))
    one_error_line(run_cli("render", small_hair, "--out", tmp_path / "g.exr", "--lod-thresholds", thresholds),
                   str(thresholds), "above")
    (tmp_path / "bad.json").write_text("[1, 2")
    one_error_line(run_cli("render", small_hair, "--out", tmp_path / "g.exr", "--lod-thresholds",
                           tmp_path / "bad.json"), "bad.json")


def test_calibration_picks_the_cheapest_tier_within_the_margin_of_every_strand():
    """At each size the cheapest tier within FLIP_MARGIN of the full strands' own FLIP (and
    cheaper) serves; the volume takes the sizes up to the first it does not serve, the
    thinned tier's rule is the widest that serves at every size the strands draw."""
    from hair_preview.addon.jobs.quality_report import FLIP_MARGIN, calibrate

    def size(distance, px, volume_flip, thin=(), volume_ms=10.0, full_ms=100.0, full_flip=0.1):
        rows = [{"knob": "lod", "label": "volume", "distance": distance, "projected_px": px, "flip": volume_flip,
                 "wall_ms": volume_ms, "config": {"lod": "volume"}},
                {"knob": "lod", "label": "raster", "distance": distance, "projected_px": px, "flip": full_flip,
                 "wall_ms": full_ms, "config": {"lod": "raster"}}]
        return rows + [{"knob": "lod", "label": f"thinned {rule:g}/px", "distance": distance, "projected_px": px,
                        "flip": flip, "wall_ms": ms, "config": {"lod": "thinned", "lod_strands_per_px": rule}}
                       for rule, flip, ms in thin]
    inside = 0.1 + FLIP_MARGIN * 0.5
    thin_ok = ((16.0, inside, 40.0), (4.0, inside, 20.0))
    rows = (size(3, 900.0, 0.3, thin_ok) + size(6, 450.0, 0.2, ((16.0, inside, 40.0), (4.0, 0.2, 20.0)))
            + size(12, 225.0, inside, thin_ok) + size(24, 110.0, 0.05, thin_ok))
    found = calibrate(rows)
    assert found["lod_volume_px"] == 225.0 and found["lod_raster_px"] == 450.0
    assert found["lod_strands_per_px"] == 16.0, "4 a pixel fails at 450 px, where the strands draw"
    by_px = {m["projected_px"]: m for m in found["measured"]}
    assert by_px[900.0]["cheapest"] == "thinned 4/px" and by_px[450.0]["cheapest"] == "thinned 16/px"
    assert by_px[110.0]["cheapest"] == "volume" and by_px[450.0]["tiers"]["thinned 4/px"]["serves"] is False
    assert by_px[450.0]["full_flip"] == 0.1
    assert calibrate(size(3, 900.0, 0.3))["lod_volume_px"] is None
    slow = size(12, 225.0, 0.05, volume_ms=200.0)
    assert calibrate(slow)["lod_volume_px"] is None                 # within the margin but not cheaper
    gap = size(6, 450.0, 0.05) + size(12, 225.0, 0.15) + size(24, 110.0, 0.05)
    assert calibrate(gap)["lod_volume_px"] == 110.0                 # not past a size it fails at
    never = size(3, 900.0, 0.3, ((8.0, 0.5, 40.0),))
    assert calibrate(never)["lod_strands_per_px"] == 0.0, "no rule serves: the tier off"
    split = size(3, 900.0, 0.3, ((8.0, 0.5, 40.0), (16.0, inside, 60.0))) + size(6, 450.0, 0.3, ((8.0, inside, 20.0),
                                                                                               (16.0, 0.5, 40.0)))
    found = calibrate(split)
    assert (found["lod_strands_per_px"], found["share_rule_misses_px"]) == (16.0, [450.0]), "most sizes, then more strands"
    whole = size(3, 900.0, 0.3, ((8.0, 0.1, 120.0),))
    whole[-1]["tiers"] = ["strands"]                               # the rule kept every strand: the full frame
    assert calibrate(whole)["lod_strands_per_px"] == 8.0


def test_calibration_says_which_transparency_technique_serves_at_every_size():
    """A peer technique is the choice only where it is within FLIP_MARGIN of the scene's own and
    faster at every size the report swept (the scene's view and each distance)."""
    from hair_preview.addon.jobs.quality_report import FLIP_MARGIN, calibrate, technique_choice

    def rows(peer_flip, peer_ms):
        out = [{"knob": "default", "label": "scene settings", "distance": None, "projected_px": 1000.0,
                "flip": 0.05, "wall_ms": 100.0},
               {"knob": "oit_technique", "label": "shortcut", "distance": None, "flip": peer_flip[0],
                "wall_ms": peer_ms[0]}]
        for i, distance in enumerate((3.0, 12.0)):
            out += [{"knob": "lod", "label": "raster", "distance": distance, "projected_px": 500.0 / (i + 1),
                     "flip": 0.05, "wall_ms": 100.0, "config": {"lod": "raster"}},
                    {"knob": "oit_technique_by_size", "label": "shortcut", "distance": distance,
                     "flip": peer_flip[i + 1], "wall_ms": peer_ms[i + 1]}]
        return out
    close = 0.05 + FLIP_MARGIN * 0.5
    found = technique_choice(rows((close,) * 3, (80.0,) * 3), "lists")
    assert found["choice"] == "shortcut" and len(found["measured"]) == 3
    assert found["measured"][0]["shortcut"]["time_ratio"] == 0.8 and found["measured"][0]["lists"]["flip"] == 0.05
    assert technique_choice(rows((close,) * 3, (80.0, 80.0, 120.0)), "lists")["choice"] == "lists", "slower once"
    assert technique_choice(rows((close, 0.1, close), (80.0,) * 3), "lists")["choice"] == "lists", "worse once"
    assert calibrate(rows((close,) * 3, (80.0,) * 3))["oit_technique"]["choice"] == "shortcut"


def test_errors_count_the_hairs_crop_not_the_empty_frame():
    from hair_preview.addon.jobs.quality_report import hair_crop
    frame = np.zeros((100, 200, 4), np.float32)
    frame[40:50, 60:70, 3] = 1.0
    rows, cols = hair_crop(frame, np.zeros_like(frame))
    assert (rows.start, rows.stop, cols.start, cols.stop) == (36, 54, 56, 74)
    assert hair_crop(np.zeros_like(frame), np.zeros_like(frame)) == (slice(None), slice(None))


def test_the_reference_samples_the_scenes_shadow_kernel_finer_not_wider():
    from hair_preview.addon.jobs.quality_report import reference_settings, same_kernel

    class Gpu:
        max_texture_size = 16384
    scene = Settings(shadow_map_size=1024, pcf_radius=2, pcf_stride=1.5)
    exact = reference_settings(scene, Gpu())
    reach = scene.pcf_radius * scene.pcf_stride / scene.shadow_map_size
    assert exact.shadow_map_size == 1024 and exact.pcf_radius == 4
    assert exact.pcf_radius * exact.pcf_stride / exact.shadow_map_size == pytest.approx(reach)
    doubled = same_kernel(exact, 2048, 3)
    assert doubled["pcf_radius"] * doubled["pcf_stride"] / 2048 == pytest.approx(reach)
    assert same_kernel(Settings(pcf_radius=0), 2048, 4) == {"shadow_map_size": 2048, "pcf_radius": 0}
