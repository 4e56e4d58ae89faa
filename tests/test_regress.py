"""Regression renders for pipelines (issue 15): baselines made with --update pass on a rerun
in another process, a changed colour fails with exit 1 naming its shots (stdout and JUnit),
shards merge into the single run's summary, missing baselines and other GL tiers are refused
naming what, an interrupted --update leaves the old baselines, and a frame renders the same
pixels twice."""
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from hair_preview.addon.jobs import regress
from hair_preview.addon.files.atomic_write import TEMP_PREFIX
from helpers import REPO, one_error_line, run_cli

FRAMES = ["--frames", "1..5", "--camera", "Camera", "--camera", "Side"]
SIZE = ["--width", "96", "--height", "64"]

SCENE = textwrap.dedent("""
    import math, sys
    import bpy
    from hair_preview.addon.blender.properties import registered
    from hair_preview.addon.blender.scene_builder import build_demo_scene
    with registered():
        hair = build_demo_scene(300, 6, "wavy", 1)
        scene = bpy.context.scene
        scene.frame_start, scene.frame_end = 1, 5
        hair.location = (0.0, 0.0, 0.0)
        hair.keyframe_insert("location", frame=1)
        hair.location = (0.06, 0.0, 0.04)
        hair.keyframe_insert("location", frame=5)
        side = bpy.data.objects.new("Side", bpy.data.cameras.new("Side"))
        scene.collection.objects.link(side)
        side.location = (1.25, 0.0, -0.05)
        side.rotation_euler = (math.radians(90.0), 0.0, math.radians(90.0))
        if "red" in sys.argv[2:]:
            colours = hair.data.attributes["Color"].data
            colours.foreach_set("color", [0.9, 0.1, 0.1, 1.0] * len(colours))
        if "moved" in sys.argv[2:]:
            for name in ("Scalp", "Neck"):
                bpy.data.objects[name].location.x += 0.05
        bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1])
""")


def make_scene(path, *changes) -> str:
    args = [sys.executable, "-c", SCENE, str(path), *changes]
    res = subprocess.run(args, capture_output=True, text=True, cwd=REPO, timeout=300)
    assert res.returncode == 0, res.stderr
    return str(path)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("regress")
    return make_scene(folder / "groom.blend"), make_scene(folder / "red.blend", "red"), folder


@pytest.fixture(scope="module")
def baselines(scenes):
    blend, _, folder = scenes
    base = folder / "baselines"
    res = run_cli("regress", blend, "--baseline", base, "--update", *FRAMES, *SIZE, "--out", folder / "upd",
                  timeout=600)
    assert res.returncode == 0, res.stderr
    return base


def test_update_writes_a_baseline_per_shot_and_a_rerun_passes(scenes, baselines, tmp_path):
    blend, _, _ = scenes
    names = sorted(p for p in os.listdir(baselines) if p.endswith(".exr"))
    assert names == sorted(f"{c}.{f:06d}.exr" for c in ("Camera", "Side") for f in range(1, 6))
    meta = json.loads((baselines / regress.META).read_text())
    assert meta["tier"] == "4.3" and len(meta["shots"]) == 10
    junit, page, result = tmp_path / "r.xml", tmp_path / "r.html", tmp_path / "r.json"
    res = run_cli("regress", blend, "--baseline", baselines, *FRAMES, *SIZE, "--junit", junit, "--html", page,
                  "--result", result, "--out", tmp_path / "out", timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "10 of 10 shots passed" in res.stdout
    shots = json.loads(result.read_text())["shots"]
    assert all(s["passed"] and s["mean_flip"] == 0.0 for s in shots)       # the same pixels, another process
    suite = ET.parse(junit).getroot().find("testsuite")
    assert suite.get("tests") == "10" and suite.get("failures") == "0" and len(suite.findall("testcase")) == 10
    assert page.read_text().count('class="shot pass"') == 10
    assert all((tmp_path / "out" / s["files"]["thumbnail"]).stat().st_size > 0 for s in shots)


def test_a_changed_colour_fails_naming_the_shots(scenes, baselines, tmp_path):
    _, red, _ = scenes
    junit = tmp_path / "r.xml"
    res = run_cli("regress", red, "--baseline", baselines, *FRAMES, *SIZE, "--junit", junit, "--out", tmp_path / "o",
                  timeout=600)
    assert res.returncode == 1, res.stderr
    failed = [line.split()[1].rstrip(":") for line in res.stdout.splitlines() if line.startswith("FAIL ")]
    assert sorted(failed) == sorted(f"{c}.{f:06d}" for c in ("Camera", "Side") for f in range(1, 6))
    cases = ET.parse(junit).getroot().iter("testcase")
    failures = [(c.get("classname").rsplit(".", 1)[1], c.get("name")) for c in cases if c.find("failure") is not None]
    assert len(failures) == 10 and ("Side", "frame 3") in failures
    assert "mean FLIP" in ET.parse(junit).getroot().find(".//failure").get("message")
    side = tmp_path / "o" / "failures" / "Camera.000001_side.png"
    assert side.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_moved_head_fails_and_without_meshes_the_shots_differ_from_the_baselines(scenes, baselines, tmp_path):
    """The demo's head (Scalp, Neck) is in every shot: moved, it fails them; drawn without it
    (--no-meshes), the hair alone differs from baselines made with it."""
    moved = make_scene(tmp_path / "moved.blend", "moved")
    res = run_cli("regress", moved, "--baseline", baselines, *FRAMES, *SIZE, "--out", tmp_path / "o", timeout=600)
    assert res.returncode == 1, res.stderr
    failed = [line.split()[1].rstrip(":") for line in res.stdout.splitlines() if line.startswith("FAIL ")]
    assert len(failed) >= 8, res.stdout
    blend, _, _ = scenes
    res = run_cli("regress", blend, "--baseline", baselines, "--frame", "1", "--camera", "Camera", *SIZE,
                  "--no-meshes", "--out", tmp_path / "n", timeout=600)
    assert res.returncode == 1 and "FAIL Camera.000001" in res.stdout, res.stdout + res.stderr


def test_shards_merge_into_the_single_run(scenes, baselines, tmp_path):
    _, red, _ = scenes
    whole = tmp_path / "whole.json"
    run_cli("regress", red, "--baseline", baselines, *FRAMES, *SIZE, "--result", whole, "--out", tmp_path / "o",
            timeout=600)
    parts = []
    for i in (1, 2, 3):
        part = tmp_path / f"shard{i}.json"
        res = run_cli("regress", red, "--baseline", baselines, *FRAMES, *SIZE, "--shard", f"{i}/3", "--result", part,
                      "--keep-going", "--out", tmp_path / "o", timeout=600)
        assert res.returncode == 0, res.stderr                     # --keep-going: the merge decides
        parts.append(part)
    sizes = [len(json.loads(p.read_text())["shots"]) for p in parts]
    assert sizes == [4, 3, 3]
    merged, junit = tmp_path / "merged.json", tmp_path / "merged.xml"
    res = run_cli("regress-merge", *parts, "--result", merged, "--junit", junit)
    assert res.returncode == 1 and "0 of 10 shots passed" in res.stdout
    strip = ("seconds",)

    def verdicts(path):
        return [{k: v for k, v in s.items() if k not in strip} for s in json.loads(path.read_text())["shots"]]
    assert verdicts(merged) == verdicts(whole)
    one_error_line(run_cli("regress-merge", parts[0], parts[2]), "missing shard(s) 2/3")
    one_error_line(run_cli("regress-merge", parts[0], parts[0], parts[1], parts[2]), "again")


def test_missing_baselines_exit_2_naming_them(scenes, baselines, tmp_path):
    blend, _, _ = scenes
    res = run_cli("regress", blend, "--baseline", baselines, "--frames", "4..7", *SIZE, "--out", tmp_path / "o")
    one_error_line(res, "Camera.000006.exr")
    assert "2 baseline(s) missing" in res.stderr
    one_error_line(run_cli("regress", blend, "--baseline", baselines, "--frames", "5..1"), "--frames")
    one_error_line(run_cli("regress", blend, "--baseline", baselines, "--shard", "4/3"), "--shard")
    one_error_line(run_cli("regress", blend, "--baseline", baselines, "--camera", "Nope"), "Nope")


def test_another_tier_is_refused_unless_asked(scenes, baselines, tmp_path):
    blend, _, _ = scenes
    args = ["regress", blend, "--baseline", baselines, "--frame", "2", "--camera", "Camera", *SIZE,
            "--out", tmp_path / "o", "--tier", "3.3"]
    one_error_line(run_cli(*args), "tier 4.3")
    res = run_cli(*args, "--allow-tier-change")
    assert res.returncode in (0, 1), res.stderr                     # compared, whatever the verdict


def test_an_interrupted_update_leaves_the_old_baselines(scenes, baselines, tmp_path):
    """SIGTERM once the update has staged its first files: none is renamed over a baseline and
    the temporaries go (addon/files/atomic_write.py)."""
    _, red, _ = scenes
    before = {p: (baselines / p).read_bytes() for p in os.listdir(baselines)}
    args = [sys.executable, "-m", "hair_preview", "regress", red, "--baseline", baselines, "--update", *FRAMES,
            *SIZE, "--out", tmp_path / "o"]
    child = subprocess.Popen([str(a) for a in args], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 300
    while not any(p.startswith(TEMP_PREFIX) for p in os.listdir(baselines)):
        assert child.poll() is None and time.monotonic() < deadline, "the update ended before it staged a file"
        time.sleep(0.02)
    child.send_signal(signal.SIGTERM)
    child.communicate(timeout=120)
    assert child.returncode != 0
    assert {p: (baselines / p).read_bytes() for p in os.listdir(baselines)} == before


def test_a_frame_renders_the_same_pixels_twice(scenes, tmp_path):
    blend, _, _ = scenes
    base = tmp_path / "twice"
    for update in (True, False):
        res = run_cli("regress", blend, "--baseline", base, "--frame", "3", "--camera", "Camera", *SIZE,
                      "--result", tmp_path / "t.json", "--out", tmp_path / "o", *(["--update"] if update else []),
                      timeout=600)
        assert res.returncode == 0, res.stderr
    shot = json.loads((tmp_path / "t.json").read_text())["shots"][0]
    assert shot["mean_flip"] == 0.0 and shot["share_above"] == 0.0


def test_baselines_written_and_read_by_a_child_python_compare_the_same(scenes, tmp_path):
    """In a Blender program the EXRs go through a child Python (exr_child: Blender's own
    OpenEXR collides with the wheel's); forced here, the round trip is exact."""
    blend, _, _ = scenes
    child = {"HAIR_PREVIEW_EXR_CHILD": "1"}
    for update in (True, False):
        res = run_cli("regress", blend, "--baseline", tmp_path / "b", "--frame", "2", "--camera", "Side", *SIZE,
                      "--result", tmp_path / "c.json", "--out", tmp_path / "o", *(["--update"] if update else []),
                      env=child, timeout=600)
        assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "c.json").read_text())["shots"][0]["mean_flip"] == 0.0


def test_shards_are_deterministic_slices_that_cover_every_shot_once():
    shots = regress.plan(list(range(1, 25)), ["B", "A"])
    slices = [regress.shard(shots, i, 5) for i in range(1, 6)]
    assert sorted(s for part in slices for s in part) == shots and len({s for p in slices for s in p}) == 48
    assert shots[0] == regress.Shot("A", 1) and regress.plan(list(range(1, 25)), ["A", "B"]) == shots
    with pytest.raises(regress.HairError):
        regress.plan([1], ["a b", "a_b"])                              # one file name for two cameras
    assert regress.parse_frames(["3..5"], [9, 4], (1, 2)) == [3, 4, 5, 9]
    assert regress.parse_frames(None, None, (1, 3)) == [1, 2, 3]


def test_png_files_decode_to_their_pixels(tmp_path):
    import zlib
    from hair_preview.addon.jobs.png_file import png_bytes
    image = np.random.default_rng(1).random((5, 7, 3))
    data = png_bytes(image)
    raw = zlib.decompress(data[data.index(b"IDAT") + 4:data.index(b"IEND") - 8])
    rows = np.frombuffer(raw, np.uint8).reshape(5, 1 + 7 * 3)
    assert (rows[:, 0] == 0).all() and np.array_equal(rows[:, 1:].reshape(5, 7, 3), np.round(image * 255))


def test_a_result_records_its_plan_as_frame_runs_that_a_merge_rebuilds():
    """RESULT.json's ``plan``: the cameras and the frames as runs; a merge checks each shard's
    shots against the slice of the plan rebuilt from it."""
    record = regress.plan_record([9, 1, 2, 3, 7, 8, 12], ["B", "A", "B"])
    assert record == {"cameras": ["A", "B"], "frames": [[1, 3], [7, 9], [12, 12]]}
    assert regress.check_plan(record, "r.json") == 14
    assert regress.planned({"plan": record}, "r.json") == regress.plan([1, 2, 3, 7, 8, 9, 12], ["A", "B"])
    for frames in ([[1, 3], [4, 5]], [[3, 1]], [[1, 2**40]], []):
        with pytest.raises(regress.HairError, match="plan.frames"):
            regress.check_plan({"cameras": ["A"], "frames": frames}, "r.json")
