"""The CLI verbs in fresh processes: output, and status 2 + one line on bad input."""
import json
import os
import struct

import numpy as np
import pytest

from hair_preview.addon.formats import hair_format
from helpers import random_strands, run_cli


@pytest.fixture
def good_hair(tmp_path):
    path = tmp_path / "good.hair"
    hair_format.write(str(path), random_strands(20, seed=1))
    return path


def test_info_reports_header(good_hair):
    res = run_cli("info", good_hair)
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    s = random_strands(20, seed=1)
    assert info["format"] == "hair-extended"
    assert (info["strands"], info["points"], info["segments"]) == (20, s.point_count, s.segment_count)
    assert info["arrays"] == ["segments", "points", "thickness", "transparency", "color", "bbox"]
    assert np.allclose(info["bbox_min"], s.bbox()[0]) and np.allclose(info["bbox_max"], s.bbox()[1])


def test_convert_tfxproj_follow_and_plain(tmp_path, tressfx_dir):
    out = tmp_path / "ponytail.hair"
    proj = os.path.join(tressfx_dir, "ponytail", "ponytail.tfxproj")
    res = run_cli("convert", proj, out, "--follow", "0", "--plain")
    assert res.returncode == 0, res.stderr
    info = json.loads(run_cli("info", out).stdout)
    assert info["format"] == "hair" and info["strands"] == 4714 and info["points"] == 4714 * 16
    assert info["arrays"] == ["points"]
    tfx = json.loads(run_cli("info", os.path.join(tressfx_dir, "ratboy", "Ratboy_mohawk.tfx")).stdout)
    assert tfx["format"] == "tfx4" and tfx["strands"] == 2228


def test_demo_scene_then_export(tmp_path):
    blend, hair = tmp_path / "demo.blend", tmp_path / "demo.hair"
    res = run_cli("demo-scene", blend, "--strands", "300", "--points", "6", "--style", "curly", "--seed", "3")
    assert res.returncode == 0, res.stderr
    res = run_cli("export", blend, hair, "--object", "Hair", "--up", "Y")
    assert res.returncode == 0, res.stderr
    info = json.loads(run_cli("info", hair).stdout)
    assert (info["strands"], info["points"]) == (300, 1800)
    assert info["bbox_max"][1] > 0.05 and info["bbox_min"][2] > -0.3, "Y-up export did not turn the groom"
    assert sorted(os.listdir(tmp_path)) == ["demo.blend", "demo.hair"]


def _truncated(data):
    return data[:-10]


def _wrong_magic(data):
    return b"NOPE" + data[4:]


def _bad_counts(data):
    return data[:8] + struct.pack("<I", 12345) + data[12:]


def _nan_point(data):
    d = bytearray(data)
    struct.pack_into("<f", d, hair_format.HEADER_SIZE + 2 * 20 + 8, float("nan"))
    return bytes(d)


@pytest.mark.parametrize("damage, message", [
    (_truncated, "truncated"), (_wrong_magic, "unknown file type"),
    (_bad_counts, "counts do not add up"), (_nan_point, "not finite")])
@pytest.mark.parametrize("verb", ["info", "convert"])
def test_bad_input_exits_2_with_one_line_and_no_file(tmp_path, good_hair, damage, message, verb):
    bad = tmp_path / "bad.hair"
    bad.write_bytes(damage(good_hair.read_bytes()))
    out = tmp_path / "out.hair"
    out.write_bytes(b"keep me")
    res = run_cli(*([verb, bad] + ([out] if verb == "convert" else [])))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {bad}: ") and message in lines[0], res.stderr
    assert out.read_bytes() == b"keep me"
    assert sorted(os.listdir(tmp_path)) == ["bad.hair", "good.hair", "out.hair"]


@pytest.mark.parametrize("args, message", [
    (["info", "{tmp}/missing.hair"], "{tmp}/missing.hair: no such file"),
    (["convert", "{good}", "{tmp}/no/such/dir/out.hair"], "out.hair: output folder does not exist"),
    (["export", "{good}", "{tmp}/x.hair"], "cannot open as a .blend"),
    (["export", "{tmp}/missing.blend", "{tmp}/x.hair"], "missing.blend: no such file"),
    (["demo-scene", "{tmp}/no/dir/x.blend"], "output folder does not exist"),
    (["convert", "{good}"], "required"),
    (["convert", "{good}", "{tmp}/x.hair", "--follow", "-1"], "error: --follow: must be 0 or more"),
])
def test_usage_and_io_errors(tmp_path, good_hair, args, message):
    fill = dict(tmp=tmp_path, good=good_hair)
    res = run_cli(*[a.format(**fill) for a in args])
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message.format(**fill) in lines[0], res.stderr
    assert sorted(os.listdir(tmp_path)) == ["good.hair"]
