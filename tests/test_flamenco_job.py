"""The Flamenco 3 job type (farm/flamenco/hair_regress.js), compiled by node against
tests/flamenco/author_stub.js, a stand-in for the Manager's job-author API: the tasks and
commands a submission makes, and the settings it refuses."""
import json
import os
import shutil
import subprocess

import pytest

from helpers import REPO

NODE = shutil.which("node")
pytestmark = pytest.mark.skipif(
    NODE is None, reason="node is not on PATH: the Flamenco job type is JavaScript, compiled here by Node.js "
                         "(Debian package nodejs, in .ci/system-packages)")

JOB_TYPE_JS = os.path.join(REPO, "farm", "flamenco", "hair_regress.js")
STUB = os.path.join(REPO, "tests", "flamenco", "author_stub.js")

BLEND = "/farm/jobs/hair-regress-7/groom.flamenco.blend"
BASELINE = "/farm/baselines/groom"
RESULTS = "/farm/results/groom-run-7"
SETTINGS = dict(blendfile=BLEND, baseline_dir=BASELINE, frames="1..24", cameras="Front, Side", lod="volume",
                threshold=0.05, pixel_threshold=0.01, shards=3, results_dir=RESULTS)
KEYS = ["blendfile", "baseline_dir", "frames", "cameras", "lod", "meshes", "threshold", "pixel_threshold", "shards",
        "results_dir"]


def run_stub(settings=None):
    args = [NODE, STUB, JOB_TYPE_JS] + ([] if settings is None else ["-"])
    return subprocess.run(args, input=None if settings is None else json.dumps(settings),
                          capture_output=True, text=True, timeout=60, cwd=REPO)


def compile_job(settings):
    res = run_stub(settings)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def tasks_of(**overrides):
    return compile_job({**SETTINGS, **overrides})["tasks"]


def refused(settings):
    """The thrown message (stderr, exit status 1)."""
    res = run_stub(settings)
    assert res.returncode == 1, res.stdout + res.stderr
    assert res.stdout == ""
    return res.stderr.strip().splitlines()[-1]


def the_command(task):
    assert len(task["commands"]) == 1, task
    command = task["commands"][0]
    assert command["name"] == "exec"
    args = command["parameters"]["args"]
    assert all(isinstance(a, str) for a in args), args
    return command["parameters"]["exe"], args


def shard_args(i, n, cameras=("Front", "Side"), lod="volume", threshold="0.05", pixel="0.01", frames="1..24"):
    camera_args = [a for c in cameras for a in ("--camera", c)]
    return ["-b", BLEND, "-c", "hair_preview", "regress", BLEND, "--baseline", BASELINE, "--frames", frames,
            *camera_args, "--lod", lod, "--threshold", threshold, "--pixel-threshold", pixel,
            "--shard", f"{i}/{n}", "--result", f"{RESULTS}/shard-{i}-of-{n}.json", "--out", f"{RESULTS}/pictures",
            "--keep-going"]


def test_three_shards_are_three_blender_tasks_and_a_merge():
    tasks = tasks_of()
    assert len(tasks) == 4
    names = [t["name"] for t in tasks]
    assert names == ["hair-regress-shard-1-of-3", "hair-regress-shard-2-of-3", "hair-regress-shard-3-of-3",
                     "hair-regress-merge"]
    for i, task in enumerate(tasks[:3], start=1):
        assert task["type"] == "blender"
        assert task["dependencies"] == []
        exe, args = the_command(task)
        assert exe == "{blender}"
        assert args == shard_args(i, 3)
        pairs = list(zip(args, args[1:]))
        for pair in (("-b", BLEND), ("-c", "hair_preview"), ("--baseline", BASELINE), ("--frames", "1..24"),
                     ("--shard", f"{i}/3"), ("--result", f"{RESULTS}/shard-{i}-of-3.json"),
                     ("--camera", "Front"), ("--camera", "Side")):
            assert pair in pairs, pair
        assert args[4] == "regress" and args[-1] == "--keep-going"


def test_the_merge_waits_for_every_shard_and_lists_their_results():
    merge = tasks_of()[3]
    assert merge["name"] == "hair-regress-merge" and merge["type"] == "misc"
    assert merge["dependencies"] == [f"hair-regress-shard-{i}-of-3" for i in (1, 2, 3)]
    exe, args = the_command(merge)
    assert exe == "{blender}"
    assert args == ["-b", "-c", "hair_preview", "regress-merge",
                    *(f"{RESULTS}/shard-{i}-of-3.json" for i in (1, 2, 3)),
                    "--junit", f"{RESULTS}/results.xml", "--html", f"{RESULTS}/report.html"]
    assert not any("*" in a for a in args)


def test_one_shard_is_one_blender_task_and_the_merge():
    tasks = tasks_of(shards=1)
    assert [t["name"] for t in tasks] == ["hair-regress-shard-1-of-1", "hair-regress-merge"]
    assert the_command(tasks[0])[1] == shard_args(1, 1)
    assert tasks[1]["dependencies"] == ["hair-regress-shard-1-of-1"]
    assert the_command(tasks[1])[1][4:] == [f"{RESULTS}/shard-1-of-1.json", "--junit", f"{RESULTS}/results.xml",
                                            "--html", f"{RESULTS}/report.html"]


def test_no_cameras_means_the_scene_camera_and_names_are_trimmed_once_each():
    args = the_command(tasks_of(cameras="")[0])[1]
    assert "--camera" not in args
    args = the_command(tasks_of(cameras=" Cam A ,Cam B,, Cam A ,")[0])[1]
    assert [args[i + 1] for i, a in enumerate(args) if a == "--camera"] == ["Cam A", "Cam B"]


def test_blender_float_properties_reach_the_command_line_as_typed():
    # A FloatProperty is 32-bit: 0.05 comes back from Blender as 0.05000000074505806.
    args = the_command(tasks_of(threshold=0.05000000074505806, pixel_threshold=0.009999999776482582, shards=2)[0])[1]
    assert args == shard_args(1, 2, threshold="0.05", pixel="0.01")
    args = the_command(tasks_of(threshold=0, pixel_threshold=1e-4)[0])[1]
    assert args == shard_args(1, 3, threshold="0", pixel="0.0001")


def test_left_out_optional_settings_take_the_job_types_defaults():
    required = {k: SETTINGS[k] for k in ("blendfile", "baseline_dir", "frames", "results_dir")}
    tasks = compile_job(required)["tasks"]
    assert len(tasks) == 5
    assert the_command(tasks[0])[1] == shard_args(1, 4, cameras=(), lod="auto")


def test_shards_may_equal_the_shots():
    assert len(tasks_of(frames="5..7", cameras="A,B", shards=6)) == 7


def test_job_type_settings():
    job_type = compile_job(None)["job_type"]
    assert job_type["label"] and job_type["description"]
    settings = {s["key"]: s for s in job_type["settings"]}
    assert [s["key"] for s in job_type["settings"]] == KEYS
    types = {k: s["type"] for k, s in settings.items()}
    assert types == dict(blendfile="string", baseline_dir="string", frames="string", cameras="string",
                         lod="string", meshes="bool", threshold="float", pixel_threshold="float", shards="int32",
                         results_dir="string")
    assert settings["blendfile"]["subtype"] == "file_path" and settings["blendfile"]["eval"] == "bpy.data.filepath"
    for key in ("baseline_dir", "results_dir"):
        assert settings[key]["subtype"] == "dir_path" and settings[key]["required"] is True
    assert settings["frames"]["eval"] == 'f"{C.scene.frame_start}..{C.scene.frame_end}"'
    assert settings["cameras"]["default"] == ""
    assert settings["lod"]["choices"] == ["raster", "thinned", "volume", "auto"] and settings["lod"]["default"] == "auto"
    assert (settings["threshold"]["default"], settings["pixel_threshold"]["default"]) == (0.05, 0.01)
    assert settings["shards"]["default"] == 4 and settings["shards"]["propargs"]["min"] == 1
    for s in job_type["settings"]:
        assert s.get("visible", "visible") in ("visible", "web", "submission", "hidden"), s
        assert s["description"], s


@pytest.mark.parametrize("key, value", [
    ("frames", "24..1"),
    ("frames", "abc"),
    ("frames", "1-24"),
    ("frames", ""),
    ("frames", "-5..3"),
    ("shards", 0),
    ("shards", -2),
    ("shards", 2.5),
    ("shards", 49),                 # 24 frames x 2 cameras = 48 shots
    ("threshold", -0.01),
    ("pixel_threshold", -1),
    ("threshold", "NaN"),
    ("baseline_dir", ""),
    ("baseline_dir", "   "),
    ("baseline_dir", "//baselines"),
    ("results_dir", ""),
    ("blendfile", ""),
    ("lod", "strands"),
    ("meshes", "no"),
    ("cameras", "-Cam"),
    ("cameras", "Cam 1, Cam_1"),    # one file name: Cam_1.000001
])
def test_bad_settings_are_refused_naming_the_setting(key, value):
    message = refused({**SETTINGS, key: value})
    assert message.startswith("hair-regress: "), message
    assert f'setting "{key}"' in message, message


def test_too_many_shards_says_how_many_shots_there_are():
    message = refused({**SETTINGS, "frames": "1..4", "cameras": "", "shards": 5})
    assert 'setting "shards"' in message and "4 shots" in message and "at most 4" in message, message
    message = refused({**SETTINGS, "shards": 49})
    assert "48 shots" in message and "24 frames x 2 cameras" in message, message


def test_meshes_off_renders_the_hair_alone():
    assert "--no-meshes" not in the_command(tasks_of()[0])[1]                 # on by default
    shard = the_command(tasks_of(meshes=False)[0])[1]
    assert shard == shard_args(1, 3) + ["--no-meshes"]
