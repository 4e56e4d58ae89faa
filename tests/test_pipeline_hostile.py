"""Hostile-but-fair input to the pipeline verbs ``report``, ``simulate`` and ``render
--lod-thresholds``: one representative case per class (tracebacks, outputs that destroy,
accepted nonsense, values out of range, warnings, leftovers). Each refusal is one ``error:``
line naming the flag or the file, exit 2, before any work, every existing file byte-identical
and no new folder; every run has numpy's warnings made errors (``python -W error``), so a
warning line would show as a traceback."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from hair_preview.addon.formats import hair_format
from helpers import REPO, one_error_line, random_strands


def run_strict(*args, cwd=None, timeout=120):
    """``python -W error -m hair_preview ...``: any warning becomes a traceback (not one line)."""
    return subprocess.run([sys.executable, "-W", "error", "-m", "hair_preview", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd or REPO)


def snapshot(folder) -> dict:
    """Every entry under ``folder``: a file's bytes, a link's target, a folder's name."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            path = os.path.join(root, name)
            key = os.path.relpath(path, folder)
            if os.path.islink(path):
                out[key] = ("link", os.readlink(path))
            elif os.path.isfile(path):
                with open(path, "rb") as handle:
                    out[key] = handle.read()
            else:
                out[key] = "folder" if os.path.isdir(path) else "other"
    return out


def refused(res, folder, before, *parts):
    """One error line holding ``parts``, and ``folder`` as it was (no new file or folder)."""
    line = one_error_line(res, *parts)
    assert snapshot(folder) == before, "a refused run changed the files"
    return line


@pytest.fixture
def hair(tmp_path):
    path = tmp_path / "small.hair"
    hair_format.write(str(path), random_strands(8, seed=1, min_points=4, max_points=6, attributes=False))
    return path


def write_tfx(path, strands=6, verts=8):
    """A TressFX v3 .tfx of ``strands`` straight guides (296-byte header, float32 xyz)."""
    import struct
    roots = np.random.default_rng(0).normal(size=(strands, 3)) * 5.0
    points = roots[:, None, :] + np.arange(verts)[None, :, None] * np.array([0.0, -1.0, 0.3])
    header = struct.pack("<fIIII", 3.0, strands, verts, 0, 0) + b"\0" * 124 + struct.pack("<6I", 296, 0, 0, 0, 0, 0)
    path.write_bytes(header + b"\0" * 128 + points.astype("<f4").tobytes())


def project(folder, project_lines="", sim_lines=""):
    """folder/p.tfxproj: one .tfx with its .tfxsim and a collision sphere, plus the lines given."""
    write_tfx(folder / "g.tfx")
    (folder / "g.tfxsim").write_text("damping 0.1\nlengthConstraintIterations 3\n" + sim_lines + "\n")
    (folder / "p.tfxproj").write_text("g.tfx 2 0.4 1.0 g.tfxsim hair\ncollision_sphere 0 10 0 3\n"
                                      + project_lines + "\n")
    return folder / "p.tfxproj"


# --- simulate: values before any work, in float32 terms; the project's own values -------------

@pytest.mark.parametrize("flags, named", [
    (["--motion", "shake:30:5e-324"], "0.001..1e+06 seconds"),      # was: math domain error
    (["--fps", "1e300"], "0.001..10000"),                           # was: numpy warnings, then a SIM.npz
    (["--fps", "1e-300"], "0.001..10000"),
    (["--motion", "jump:1e308"], "+-10000 metres"),                 # was: 6-16 warning lines
    (["--motion", "shake:3601"], "+-3600 degrees"),
    (["--motion", "turn:90:nan"], "0.001..1e+06 seconds"),
    (["--substeps", "33"], "1..32"),
    (["--iterations", "51"], "0..50"),
    (["--frames", "0"], "1..100000"),
])
def test_simulate_refuses_values_outside_their_ranges_before_any_work(hair, tmp_path, flags, named):
    before = snapshot(tmp_path)
    res = run_strict("simulate", hair, "--frames", 3, "--out", tmp_path / "sim.npz", *flags)   # the last --frames counts
    refused(res, tmp_path, before, f"error: {flags[0]}: ", named)


@pytest.mark.parametrize("project_lines, sim_lines, where, named", [
    ("lengthConstraintIterations inf", "", "p.tfxproj", "whole number in 0..50"),   # was: OverflowError
    ("localShapeMatchingIterations 2.5", "", "p.tfxproj", "whole number in 0..50"),
    ("", "lengthConstraintIterations 1e300", "g.tfxsim", "whole number in 0..50"),
    ("", "gravityMagnitude 1e30", "g.tfxsim", "0..10000"),
    ("collision_sphere 1e38 0 0 1", "", "p.tfxproj", "line 3: a collision sphere"),  # was: warnings
    ("collision_sphere 0 0 0 -1", "", "p.tfxproj", "line 3: a collision sphere"),
])
def test_simulate_refuses_project_and_tfxsim_values_naming_the_file(tmp_path, project_lines, sim_lines, where, named):
    path = project(tmp_path, project_lines, sim_lines)
    before = snapshot(tmp_path)
    res = run_strict("simulate", path, "--frames", 3, "--backend", "numpy", "--out", tmp_path / "sim.npz")
    refused(res, tmp_path, before, f"{where}: ", named)


def test_simulate_refuses_an_output_that_is_one_of_the_projects_files(tmp_path):
    path = project(tmp_path)
    before = snapshot(tmp_path)
    refused(run_strict("simulate", path, "--frames", 2, "--report", tmp_path / "g.tfxsim"), tmp_path, before,
            "g.tfxsim: --report is an input")


def test_simulate_refuses_a_motion_that_carries_tiny_hair_beyond_float32(tmp_path):
    path = tmp_path / "tiny.hair"
    strands = random_strands(8, seed=1, min_points=4, max_points=6, attributes=False)
    strands.points = strands.points * np.float32(2e-6)
    hair_format.write(str(path), strands)
    before = snapshot(tmp_path)
    refused(run_strict("simulate", path, "--frames", 3, "--motion", "jump:1e4", "--backend", "numpy"),
            tmp_path, before, "error: --motion: ", "too coarse")


def test_simulate_at_the_edges_of_every_range_runs_without_a_warning(hair, tmp_path):
    for flags in (["--fps", "1e4", "--substeps", "32", "--motion", "shake:3600:1e-3"],
                  ["--fps", "1e-3", "--substeps", "1", "--motion", "jump:1e4:1e6"]):
        res = run_strict("simulate", hair, "--frames", 3, "--backend", "numpy", "--out", tmp_path / "s.npz", *flags)
        assert res.returncode == 0 and not res.stderr.strip(), res.stderr
        with np.load(tmp_path / "s.npz") as data:
            assert np.isfinite(data["points"]).all()


# --- render --lod-thresholds: one reading, the same refusals for every input ---------------------

CALIBRATIONS = {
    "corrupt": ("[1, 2", "not a report's calibration.json"),
    "true": ("true", "found true"),
    "false": ("false", "found false"),
    "400 digits": ('{"lod_raster_px": 1' + "0" * 400 + "}", "an integer of 401 digits"),   # was: OverflowError
    "no thresholds": ("{}", "holds neither"),
    "both null": ('{"lod_raster_px": null, "lod_volume_px": null}', "found no LoD thresholds"),
    "a string": ('{"lod_raster_px": "40"}', "must be int or float"),
    "NaN": ('{"lod_volume_px": NaN}', "NaN"),
    "crossed": ('{"lod_raster_px": 10, "lod_volume_px": 20}', "above"),
}


@pytest.mark.parametrize("input_kind", [".hair", ".blend"])
@pytest.mark.parametrize("name", list(CALIBRATIONS))
def test_lod_thresholds_are_refused_alike_for_every_input(hair, tmp_path, input_kind, name):
    """A .blend's were ignored whatever the file held; the .blend here is only its magic (the
    calibration is refused before the scene is opened)."""
    text, named = CALIBRATIONS[name]
    calibration = tmp_path / "calibration.json"
    calibration.write_text(text)
    source = hair
    if input_kind == ".blend":
        source = tmp_path / "scene.blend"
        source.write_bytes(b"BLENDER-v405")
    before = snapshot(tmp_path)
    res = run_strict("render", source, "--out", tmp_path / "f.exr", "--width", 16, "--height", 16,
                     "--lod-thresholds", calibration)
    refused(res, tmp_path, before, f"error: {calibration}: ", named)


def test_lod_thresholds_may_not_be_an_output(hair, tmp_path):
    calibration = tmp_path / "calibration.json"
    calibration.write_text('{"lod_raster_px": 500.0, "lod_volume_px": 100.0}')
    before = snapshot(tmp_path)
    refused(run_strict("render", hair, "--out", tmp_path / "f.exr", "--report", calibration, "--lod-thresholds",
                       calibration), tmp_path, before, "--report is an input")


def test_lod_thresholds_apply_to_a_blend_scene_and_its_objects(tmp_path):
    scene = tmp_path / "scene.blend"
    assert run_strict("demo-scene", scene, "--strands", 200, "--points", 6).returncode == 0
    calibration = tmp_path / "calibration.json"
    calibration.write_text('{"lod_raster_px": 5000.0, "lod_volume_px": 4000.0}')
    report = tmp_path / "r.json"
    res = run_strict("render", scene, "--out", tmp_path / "f.exr", "--report", report, "--width", 48, "--height", 32,
                     "--lod", "auto", "--lod-thresholds", calibration, timeout=300)
    assert res.returncode == 0, res.stderr
    (obj,) = json.loads(report.read_text())["objects"]
    assert obj["lod"] == "volume" and "4000 px" in obj["reason"]
    calibration.write_text('{"lod_volume_px": 50.0}')                  # above the scene's own 40 px
    one_error_line(run_strict("render", scene, "--out", tmp_path / "g.exr", "--lod-thresholds", calibration),
                   str(calibration), "the scene's lod_raster_px")


# --- report --out: refused before the sweep; replaces only an earlier report, never via a link ---

ROWS = [{"id": f"r{i:03d}", "knob": "default", "label": "v", "distance": None, "lod": ["raster"], "mode": "full",
         "wall_ms": 1.0 + i, "gpu_ms": 1.0, "flip": 0.1, "flip_above": 0.0, "rmse": 0.01, "psnr": 40.0,
         "projected_px": 50.0, "config": {}} for i in range(2)]


def fake_report(scene="earlier.hair") -> tuple:
    """(report, images) as run_report gives them, made up: what write_report_folder takes."""
    report = {"scene": scene, "rows": ROWS, "renderer": "test", "date": "2025-01-01",
              "machine": {"system": "Linux", "machine": "x86_64"}, "size": [8, 4], "metric": "mean FLIP",
              "reference": {"description": "2x2", "wall_ms": 1.0, "convergence": {}},
              "left_out": {"passes": [], "saved": {}}, "calibration": {"flip_margin": 0.02, "lod_volume_px": None}}
    frame = np.full((4, 8, 4), 0.5, np.float32)
    return report, {"reference": frame, **{r["id"]: (frame, np.zeros((4, 8), np.float32), frame) for r in ROWS}}


@pytest.fixture
def earlier(tmp_path):
    """tmp_path/earlier: a report folder written by write_report_folder."""
    from hair_preview.addon.jobs.report_page import write_report_folder
    folder = tmp_path / "earlier"
    write_report_folder(str(folder), *fake_report(), calibration=True)
    return folder


def _link(tmp_path, earlier):
    os.symlink(earlier.name, tmp_path / "link")
    return tmp_path / "link"


def _report_json_of_nothing(tmp_path, earlier):
    folder = tmp_path / "busy"                                       # was: replaced whole, notes.txt gone
    folder.mkdir()
    (folder / "report.json").write_text("{}")
    (folder / "notes.txt").write_text("keep me")
    return folder


def _stranger_in_img(tmp_path, earlier):
    (earlier / "img" / "holiday.png").write_bytes(b"\x89PNG")
    return earlier


def _linked_member(tmp_path, earlier):
    (tmp_path / "precious.html").write_text("keep me")
    os.unlink(earlier / "index.html")
    os.symlink(tmp_path / "precious.html", earlier / "index.html")
    return earlier


@pytest.mark.parametrize("make, named", [
    (lambda tmp_path, earlier: "", "error: --out: the output folder path is empty"),   # was: sweep, then os.replace
    (_link, "is a symbolic link"),                                                      # was: sweep, then rmtree
    (lambda tmp_path, earlier: str(_link(tmp_path, earlier)) + "/", "is a symbolic link"),
    (_report_json_of_nothing, "'notes.txt', which no report writes"),
    (_stranger_in_img, "'holiday.png', which the earlier report's rows do not name"),
    (_linked_member, "'index.html', a symbolic link"),
    (lambda tmp_path, earlier: tmp_path / "missing" / "out", "its parent folder does not exist"),
    (lambda tmp_path, earlier: ".", "names no folder"),
])
def test_report_out_is_refused_before_the_sweep(hair, tmp_path, earlier, make, named):
    out = make(tmp_path, earlier)
    before = snapshot(tmp_path)
    res = run_strict("report", hair, "--out", out, "--quick", "--width", 16, "--height", 16, cwd=tmp_path)
    refused(res, tmp_path, before, named)        # one line: no "report:" progress, so no sweep ran


def test_report_refuses_a_report_json_that_is_no_report(hair, tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "report.json").write_text("{}")
    before = snapshot(tmp_path)
    refused(run_strict("report", hair, "--out", folder, "--quick"), tmp_path, before, "not a report's")


def test_an_earlier_report_is_replaced_and_a_failed_one_leaves_everything_as_it_was(tmp_path, earlier):
    from hair_preview.addon.jobs.report_page import write_report_folder
    report, images = fake_report("new.hair")
    write_report_folder(str(earlier), report, images)                # its own files only: replaced
    assert json.loads((earlier / "report.json").read_text())["scene"] == "new.hair"
    assert not (earlier / "calibration.json").exists()
    before = snapshot(tmp_path)
    del images["r001"]                                               # fails half way through the pictures
    for target in (earlier, tmp_path / "fresh"):
        with pytest.raises(KeyError):
            write_report_folder(str(target), report, images)
        assert snapshot(tmp_path) == before                          # no staging folder, no fresh/, earlier kept


def test_an_interrupted_report_leaves_no_folder(hair, tmp_path):
    """SIGTERM during the sweep: exit 143, nothing new beside the hair."""
    import signal
    import time
    proc = subprocess.Popen([sys.executable, "-m", "hair_preview", "report", str(hair), "--out", str(tmp_path / "rep"),
                             "--quick", "--width", "16", "--height", "16"], cwd=REPO, stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()                                    # the sweep has begun
    assert line.startswith("report: "), line
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM
    assert sorted(os.listdir(tmp_path)) == ["small.hair"]
