"""The render verb end to end: EXR channels, PNG, report; errors exit 2."""
import json
import os

import numpy as np
import pytest

from hair_preview.addon.jobs.frame_files import read_exr
from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.formats import hair_format
from helpers import run_cli


@pytest.fixture(scope="module")
def small_hair(tmp_path_factory):
    path = tmp_path_factory.mktemp("render") / "groom.hair"
    hair_format.write(str(path), scalp_groom(3000, 8, "wavy", seed=2))
    return path


def test_render_hair_file_writes_exr_png_and_report(small_hair, tmp_path):
    exr, png, rep = tmp_path / "f.exr", tmp_path / "f.png", tmp_path / "r.json"
    res = run_cli("render", small_hair, "--out", exr, "--png", png, "--report", rep,
                  "--width", 96, "--height", 64)
    assert res.returncode == 0, res.stderr
    channels = read_exr(str(exr))
    assert {"R", "G", "B", "A", "Z", "coverage", "shadow"} <= set(channels)
    for name, image in channels.items():
        assert image.shape == (64, 96) and np.isfinite(image).all(), name
    alpha = channels["A"]
    assert 0.01 < alpha.mean() < 0.9 and alpha.max() > 0.9, "the auto-framed groom should cover part of the frame"
    assert (channels["R"][alpha == 0] == 0).all(), "colour is premultiplied: no colour without alpha"
    assert channels["Z"][alpha == 0].min() >= 1e9
    report = json.loads(rep.read_text())
    for key in ("width", "height", "strands", "segments", "lod", "passes", "total_gpu_ms", "wall_ms"):
        assert key in report
    assert (report["width"], report["height"], report["strands"], report["lod"]) == (96, 64, 3000, "raster")
    for entry in report["passes"]:
        assert set(entry) >= {"name", "ran", "reason", "gpu_ms"} and entry["reason"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_render_blend_uses_its_camera(tmp_path):
    blend = tmp_path / "demo.blend"
    assert run_cli("demo-scene", blend, "--strands", 3000, "--points", 6).returncode == 0
    exr = tmp_path / "f.exr"
    res = run_cli("render", blend, "--out", exr, "--width", 80, "--height", 45)
    assert res.returncode == 0, res.stderr
    channels = read_exr(str(exr))
    assert channels["A"].shape == (45, 80) and channels["A"].max() > 0.9
    res = run_cli("render", blend, "--out", exr, "--camera", "Nope")
    assert res.returncode == 2 and "no object named 'Nope'" in res.stderr


@pytest.mark.parametrize("args, message", [
    (["{tmp}/missing.hair", "--out", "{tmp}/x.exr"], "missing.hair: no such file"),
    (["{hair}", "--out", "{tmp}/no/dir/x.exr"], "output folder does not exist"),
    (["{hair}", "--out", "{tmp}/x.exr", "--width", "0"], "error: --width: must be 1 or more"),
    (["{hair}", "--out", "{tmp}/x.exr", "--camera", "Cam"], "--camera needs a .blend"),
])
def test_render_errors(small_hair, tmp_path, args, message):
    res = run_cli("render", *[a.format(tmp=tmp_path, hair=small_hair) for a in args])
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], res.stderr
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("lod", ["raster", "volume"])
def test_render_tressfx_asset_in_centimetres_shows_the_hair(tressfx_dir, tmp_path, lod):
    """TressFX files carry no thickness and are in centimetres: the default diameter must be
    taken in those units, or the strands come out 100 times too thin to see."""
    exr = tmp_path / "t.exr"
    res = run_cli("render", os.path.join(tressfx_dir, "ratboy", "Ratboy_mohawk.tfx"), "--out", exr,
                  "--width", 96, "--height", 64, "--lod", lod)
    assert res.returncode == 0, res.stderr
    alpha = read_exr(str(exr))["A"]
    assert (alpha > 0.3).sum() > 50, f"{lod}: the mohawk is barely visible"
