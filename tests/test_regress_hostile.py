"""Hostile-but-fair input to ``regress`` and ``regress-merge`` (issue 21): one case per class —
tracebacks, hangs, outputs that would destroy inputs, accepted nonsense, memory, leftovers.
Each exits 2 with one ``error:`` line naming the path or flag, leaves every existing output
byte-identical and no new folder behind."""
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import time

import pytest

from hair_preview.addon.strands import HairError
from hair_preview.addon.files.atomic_write import TEMP_PREFIX, staged_outputs
from helpers import REPO, one_error_line, run_cli
from test_regress import make_scene

SIZE = ["--width", "48", "--height", "32"]
PLAN = ["--frames", "1..3", "--camera", "Camera"]
OUTPUTS = {"--result": "r.json", "--junit": "r.xml", "--html": "r.html"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A scene, its baselines (3 shots) and the two shard results of a compare run."""
    folder = tmp_path_factory.mktemp("hostile_regress")
    blend = make_scene(folder / "groom.blend")
    base = folder / "base"
    res = run_cli("regress", blend, "--baseline", base, "--update", *PLAN, *SIZE, "--out", folder / "u")
    assert res.returncode == 0, res.stderr
    shards = []
    for i in (1, 2):
        shards.append(folder / f"shard{i}.json")
        res = run_cli("regress", blend, "--baseline", base, *PLAN, *SIZE, "--shard", f"{i}/2", "--result", shards[-1],
                      "--out", folder / "o")
        assert res.returncode == 0, res.stderr
    return {"blend": blend, "base": base, "shards": [json.loads(p.read_text()) for p in shards]}


def tree(*roots) -> dict:
    """Every entry under ``roots``: a file's bytes, else its file type."""
    found = {}
    for root in map(str, roots):
        for folder, _, files in os.walk(root):
            found[folder] = "folder"
            for name in files:
                path = os.path.join(folder, name)
                mode = os.lstat(path).st_mode
                found[path] = open(path, "rb").read() if stat.S_ISREG(mode) else stat.S_IFMT(mode)
    return found


def outputs(tmp_path) -> list:
    """--result, --junit and --html, each an existing file the failed run must leave as it was."""
    args = []
    for flag, name in OUTPUTS.items():
        (tmp_path / name).write_text(f"an earlier {name}\n")
        args += [flag, tmp_path / name]
    return args


def refused(res, roots, before, *parts) -> str:
    line = one_error_line(res, *parts)
    assert tree(*roots) == before, "an output, a baseline or a folder changed"
    return line


def baseline_copy(run, tmp_path):
    copy = tmp_path / "base"
    shutil.copytree(run["base"], copy)
    return copy


def unwritable_folder(tmp_path):
    """A folder this process cannot write into: mode 0o555, or immutable where root ignores modes."""
    folder = tmp_path / "locked"
    folder.mkdir()
    if os.geteuid() != 0:
        folder.chmod(0o555)
    elif subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode != 0:
        pytest.skip("root ignores folder modes and chattr +i is not available")
    return folder


def unlock(tmp_path):
    folder = tmp_path / "locked"
    if folder.exists():
        subprocess.run(["chattr", "-i", str(folder)], capture_output=True)
        folder.chmod(0o755)


# -- regress: (name, build(run, tmp_path) -> (args, baseline folder, parts the line holds)) -----------------
def _out_is_a_file(run, tmp_path):
    (tmp_path / "pictures").write_text("not a folder")
    return ["--out", tmp_path / "pictures"], run["base"], [tmp_path / "pictures", "--out", "not a folder"]


def _out_in_a_locked_folder(run, tmp_path):
    folder = unwritable_folder(tmp_path)
    return ["--out", folder / "out"], run["base"], [folder / "out", "--out", "cannot be made"]


def _baseline_json_of_wrong_type(run, tmp_path):
    base = baseline_copy(run, tmp_path)
    (base / "baseline.json").write_text('{"tier": 4.3, "renderer": "x"}')
    return [], base, [base / "baseline.json", "field 'tier' must be str"]


def _baseline_json_is_a_fifo(run, tmp_path):
    base = baseline_copy(run, tmp_path)
    (base / "baseline.json").unlink()
    os.mkfifo(base / "baseline.json")
    return [], base, [base / "baseline.json", "is a FIFO"]


def _result_over_a_baseline(run, tmp_path):
    base = baseline_copy(run, tmp_path)
    return ["--result", base / "Camera.000001.exr"], base, [base / "Camera.000001.exr", "--result", "--baseline folder"]


def _junit_over_baseline_json_on_update(run, tmp_path):
    base = baseline_copy(run, tmp_path)
    return ["--update", "--junit", base / "baseline.json"], base, [base / "baseline.json", "--junit"]


def _html_is_the_result(run, tmp_path):
    return ["--html", tmp_path / OUTPUTS["--result"]], run["base"], [tmp_path / OUTPUTS["--result"], "--html"]


def _frame_beyond_blender(run, tmp_path):
    return ["--update", "--frame", "2000000"], tmp_path / "new_base", ["--frame", "1048574"]


def _frames_beyond_blender(run, tmp_path):
    return ["--update", "--frames", "1048570..1048580"], tmp_path / "new_base", ["--frames", "1048580"]


def _baseline_exr_links_to_dev_zero(run, tmp_path):
    base = baseline_copy(run, tmp_path)
    (base / "Camera.000002.exr").unlink()
    os.symlink("/dev/zero", base / "Camera.000002.exr")
    return [], base, [base / "Camera.000002.exr", "character device"]


def _pixels_unreadable_after_the_folders_were_made(run, tmp_path):
    """The header reads (checked before the first render), the pixels do not: the run fails
    after it made --out/ and --out/thumbs/, and removes them."""
    base = baseline_copy(run, tmp_path)
    data = (base / "Camera.000003.exr").read_bytes()
    (base / "Camera.000003.exr").write_bytes(data[:len(data) // 2])
    return ["--out", tmp_path / "new" / "out"], base, [base / "Camera.000003.exr", "not a readable baseline EXR"]


REGRESS_CASES = {
    "traceback: --out is a file": _out_is_a_file,
    "traceback: --out in a folder that cannot be written": _out_in_a_locked_folder,
    "traceback: baseline.json field of a wrong type": _baseline_json_of_wrong_type,
    "hang: baseline.json is a FIFO": _baseline_json_is_a_fifo,
    "destroys: --result is a baseline": _result_over_a_baseline,
    "destroys: --junit is baseline.json (--update)": _junit_over_baseline_json_on_update,
    "destroys: --html is --result": _html_is_the_result,
    "nonsense: --frame beyond Blender's": _frame_beyond_blender,
    "nonsense: --frames beyond Blender's": _frames_beyond_blender,
    "memory: a baseline links to /dev/zero": _baseline_exr_links_to_dev_zero,
    "leftovers: a run failing after it made its folders": _pixels_unreadable_after_the_folders_were_made,
}


@pytest.mark.parametrize("case", list(REGRESS_CASES))
def test_regress_refuses(run, tmp_path, case):
    extra, base, parts = REGRESS_CASES[case](run, tmp_path)
    args = ["regress", run["blend"], "--baseline", base, *PLAN, *SIZE, *outputs(tmp_path)]
    if "--out" not in extra:
        args += ["--out", tmp_path / "out"]
    args += extra
    before = tree(tmp_path, run["base"])
    try:
        refused(run_cli(*args, timeout=60), [tmp_path, run["base"]], before, *parts)
    finally:
        unlock(tmp_path)


def test_a_baseline_claiming_a_huge_frame_fails_on_its_size_without_reading_it(run, tmp_path):
    """A 1 KB-class EXR whose header says 60000 x 60000: the shot fails on its size (exit 1),
    nothing allocated for the 53 GiB its pixels would be."""
    import struct
    base = baseline_copy(run, tmp_path)
    data = bytearray((base / "Camera.000001.exr").read_bytes())
    for name in (b"dataWindow\0box2i\0", b"displayWindow\0box2i\0"):
        struct.pack_into("<4i", data, data.index(name) + len(name) + 4, 0, 0, 59999, 59999)
    (base / "Camera.000001.exr").write_bytes(bytes(data))
    res = run_cli("regress", run["blend"], "--baseline", base, *PLAN, *SIZE, "--out", tmp_path / "out", timeout=60)
    assert res.returncode == 1, res.stderr
    assert "FAIL Camera.000001: size 48x32 against the baseline's 60000x60000" in res.stdout
    assert res.stderr == ""


def test_an_interrupted_regress_leaves_no_folder_it_made(run, tmp_path):
    """SIGTERM once --out/thumbs/ is made: the new --baseline, --out and the folder above them go."""
    args = [sys.executable, "-m", "hair_preview", "regress", run["blend"], "--update", "--baseline",
            tmp_path / "new" / "base", "--frames", "1..5", "--camera", "Camera", *SIZE, "--out", tmp_path / "new" / "out"]
    child = subprocess.Popen([str(a) for a in args], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not (tmp_path / "new" / "out" / "thumbs").is_dir():
        assert child.poll() is None and time.monotonic() < deadline, "the run ended before it made its folders"
        time.sleep(0.01)
    child.send_signal(signal.SIGTERM)
    _, err = child.communicate(timeout=60)
    assert child.returncode == 128 + signal.SIGTERM, err
    assert os.listdir(tmp_path) == [], "a folder the run made is left"


def test_a_failed_batch_removes_the_folders_it_made_and_keeps_the_others(tmp_path):
    """addon/files/atomic_write.py: OutputBatch.folder's folders go with an uncommitted batch (a
    folder that something else filled stays); a committed one keeps them."""
    (tmp_path / "there").mkdir()
    with pytest.raises(HairError):
        with staged_outputs() as batch:
            batch.folder(str(tmp_path / "there" / "a" / "b"), "--out")
            batch.folder(str(tmp_path / "filled"), "--out")
            (tmp_path / "filled" / "theirs").write_text("not this run's")
            open(batch.add(str(tmp_path / "there" / "a" / "b" / "x.png"), ".png"), "wb").close()
            raise HairError("the run failed")
    assert sorted(os.listdir(tmp_path)) == ["filled", "there"] and os.listdir(tmp_path / "there") == []
    with staged_outputs() as batch:
        made = batch.folder(str(tmp_path / "made"), "--out")
        open(batch.add(os.path.join(made, "x.png"), ".png"), "wb").close()
    assert os.listdir(tmp_path / "made") == ["x.png"]


# -- regress-merge: (name, change(results) or a file, parts the line holds) ------------------------------------
def _set(index, path, value):
    def change(results):
        record = results[index]
        for key in path[:-1]:
            record = record[key]
        record[path[-1]] = value
    return change


def _drop(index, path):
    def change(results):
        record = results[index]
        for key in path[:-1]:
            record = record[key]
        del record[path[-1]]
    return change


def _copy_shot(results):
    """A 3-shot run whose second shard also lists the first shard's shot: '4 of 4' before."""
    results[1]["shots"].append(dict(results[0]["shots"][0]))


def _swap_shot(results):
    results[1]["shots"][0] = dict(results[0]["shots"][0])


def _nan_flip(results):
    results[0]["shots"][0]["mean_flip"] = float("nan")          # written as NaN below


MERGE_CASES = {
    "traceback: shard given as an int": (_set(0, ["shard"], 1), 0, "field 'shard' must be list"),
    "traceback: passed as a string": (_set(0, ["shots", 0, "passed"], "yes"), 0, "field 'shots[0].passed'"),
    "traceback: camera missing": (_drop(1, ["shots", 0, "camera"]), 1, "field 'shots[0].camera' is missing"),
    "traceback: NaN FLIP": (_nan_flip, 0, "NaN"),
    "traceback: null threshold": (_set(1, ["thresholds", "flip"], None), 1, "field 'thresholds.flip' is null"),
    "nonsense: shard [2, 1]": (_set(1, ["shard"], [2, 1]), 1, "field 'shard[0]' is 2"),
    "nonsense: a shard relabelled to a duplicate index": (_set(1, ["shard"], [1, 2]), 1, "shard 1/2 again"),
    "nonsense: a shot listed by two shards": (_copy_shot, 1, "field 'shots' holds 2; shard 2/2 of its plan's 3"),
    "nonsense: a shot swapped for another shard's": (_swap_shot, 1, "Camera.000001 is another shard's"),
    "nonsense: a shot dropped": (lambda r: r[0]["shots"].pop(), 0, "lacks 1 of its 2 shots"),
    "nonsense: another plan": (_set(1, ["plan", "frames"], [[1, 4]]), 1, "field 'plan' differs"),
    "nonsense: other thresholds": (_set(1, ["thresholds", "pixel"], 0.5), 1, "field 'thresholds' differs"),
    "memory: 10^12 shards in a small file": (_set(0, ["shard"], [1, 10 ** 12]), 0, "field 'shard[1]' is 1000000000000"),
    "hang: a FIFO": ("fifo", 0, "is a FIFO"),
    "memory: a link to /dev/zero": ("/dev/zero", 1, "is a character device"),
}


def _results(run, tmp_path, change) -> list:
    results = json.loads(json.dumps(run["shards"]))
    if callable(change):
        change(results)
    paths = []
    for i, result in enumerate(results):
        paths.append(tmp_path / f"shard{i + 1}.json")
        paths[-1].write_text(json.dumps(result))           # NaN and all, as a hand-edited file would
    if change == "fifo":
        paths[0].unlink()
        os.mkfifo(paths[0])
    elif change == "/dev/zero":
        paths[1].unlink()
        os.symlink("/dev/zero", paths[1])
    return paths


def test_the_shards_of_the_fixture_merge(run, tmp_path):
    paths = _results(run, tmp_path, None)
    res = run_cli("regress-merge", *paths, "--result", tmp_path / "m.json")
    assert res.returncode == 0 and "3 of 3 shots passed" in res.stdout, res.stdout + res.stderr
    merged = json.loads((tmp_path / "m.json").read_text())
    assert [s["name"] for s in merged["shots"]] == [f"Camera.{f:06d}" for f in (1, 2, 3)]
    assert merged["plan"] == {"cameras": ["Camera"], "frames": [[1, 3]]}


@pytest.mark.parametrize("case", list(MERGE_CASES))
def test_regress_merge_refuses(run, tmp_path, case):
    change, bad, part = MERGE_CASES[case]
    paths = _results(run, tmp_path, change)
    given = outputs(tmp_path)
    before = tree(tmp_path)
    line = refused(run_cli("regress-merge", *paths, *given, timeout=60), [tmp_path], before, paths[bad], part)
    assert line.startswith(f"error: {paths[bad]}: "), line


def test_regress_merge_refuses_an_output_that_is_one_of_its_results(run, tmp_path):
    paths = _results(run, tmp_path, None)
    before = tree(tmp_path)
    refused(run_cli("regress-merge", *paths, "--junit", paths[1]), [tmp_path], before, paths[1], "--junit")
    assert not any(p.startswith(TEMP_PREFIX) for p in os.listdir(tmp_path))
