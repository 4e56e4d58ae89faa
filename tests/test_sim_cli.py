"""``simulate --param NAME=VALUE`` (issue 25, item 6): any SimParams field from the command line,
over the profile, the project's files and --substeps/--iterations, refused (one error line,
status 2, nothing written) when its name, type or range is wrong; REPORT.json lists what was
applied and carries the energies (kinetic from the frames, the solver's own, potential)."""
import json
from dataclasses import fields
from types import SimpleNamespace

import numpy as np
import pytest

from hair_preview.addon.cli import main
from hair_preview.addon.formats import hair_format
from hair_preview.addon.jobs.sim_job import read_cache
from hair_preview.addon.sim import overrides
from hair_preview.addon.sim.params import SimParams
from hair_preview.addon.strands import StrandSet
from helpers import one_error_line, run_cli
from test_pipeline_hostile import project

STRICT = {"PYTHONWARNINGS": "error"}        # a numpy warning would be a traceback, not a clean run


@pytest.fixture
def sideways(tmp_path):
    """Three chains of 8 segments, 0.4 m sideways (+x) from their roots: gravity pulls them down."""
    s = np.linspace(0.0, 0.4, 9, dtype=np.float32)
    roots = np.array([[0.0, y, 0.0] for y in (-0.05, 0.0, 0.05)], np.float32)
    path = tmp_path / "chains.hair"
    hair_format.write(str(path), StrandSet.from_counts((roots[:, None] + s[:, None] * [1, 0, 0]).reshape(-1, 3)
                                                       .astype(np.float32), 9))
    return path


def simulate(tmp_path, source, *params, frames=8):
    """(final points, report) of a numpy run with each ``--param`` given."""
    out, rep = tmp_path / "sim.npz", tmp_path / "sim.json"
    flags = [x for p in params for x in ("--param", p)]
    res = run_cli("simulate", source, "--frames", frames, "--backend", "numpy", "--out", out, "--report", rep,
                  *flags, env=STRICT)
    assert res.returncode == 0, res.stderr
    return read_cache(str(out))["points"], json.loads(rep.read_text())


def test_an_override_changes_the_result(tmp_path, sideways):
    damped, _ = simulate(tmp_path, sideways, "damping=1")
    free, report = simulate(tmp_path, sideways, "damping=0")
    assert report["overrides"] == {"damping": 0.0} and report["settings"]["chains"]["damping"] == 0.0
    assert np.abs(damped[-1] - free[-1]).max() > 1e-3
    still, report = simulate(tmp_path, sideways, "gravity=0")
    assert np.abs(still - still[0]).max() < 1e-6                     # no force: the rest pose holds
    assert all(f["kinetic_energy"] == 0.0 and f["potential_energy"] == 0.0 for f in report["frames"])
    assert (free[-1][:, 2] < -0.05).any()                            # with gravity the tips fell


def test_repeated_params_all_apply_and_the_last_of_a_name_wins(tmp_path, sideways):
    _, report = simulate(tmp_path, sideways, "damping=0.3", "collisions=off", "wind_direction=0,1,0",
                         "wind_strength=2", "local_iterations=4", "damping=0.6", frames=3)
    applied = {"damping": 0.6, "collisions": False, "wind_direction": [0.0, 1.0, 0.0], "wind_strength": 2.0,
               "local_iterations": 4}
    assert report["overrides"] == applied
    assert {k: report["settings"]["chains"][k] for k in applied} == applied
    keys = {"kinetic_energy", "solver_kinetic_energy", "potential_energy"}
    assert all(keys <= set(f) for f in report["frames"]) and report["frames"][0]["kinetic_energy"] == 0.0


def test_the_bounds_keep_the_solver_free_of_numpy_warnings(tmp_path, sideways):
    """The largest values the generic bounds let through run clean under -W error."""
    _, report = simulate(tmp_path, sideways, f"wind_seed={overrides.MAX_WHOLE}", "wind_strength=5",
                         "wind_turbulence=1", f"max_speed={overrides.MAX_NUMBER:g}",
                         f"vsp_threshold={overrides.MAX_NUMBER:g}", "gravity_direction=1e9,0,-1e9", frames=3)
    assert report["settings"]["chains"]["wind_seed"] == overrides.MAX_WHOLE


def test_param_wins_over_the_profile_the_files_and_the_flags(tmp_path):
    path = project(tmp_path)                    # its .tfxsim: damping 0.1, lengthConstraintIterations 3
    rep = tmp_path / "sim.json"
    res = run_cli("simulate", path, "--frames", 1, "--backend", "numpy", "--profile", "wet", "--iterations", 5,
                  "--substeps", 3, "--param", "length_iterations=7", "--param", "substeps=4", "--param", "max_substep=1",
                  "--param", "gravity=3", "--report", rep, env=STRICT)
    assert res.returncode == 0, res.stderr
    settings = json.loads(rep.read_text())["settings"]
    assert settings and all(
        (s["damping"], s["local_iterations"], s["length_iterations"], s["substeps"], s["gravity"]) == (0.1, 5, 7, 4, 3.0)
        for s in settings.values())            # the file over the profile, the flags over it, --param over all


def test_every_setting_but_the_scenes_units_is_settable():
    """Generic over SimParams' fields: each default, written as --param would take it, reads back."""
    for f in fields(SimParams):
        if f.name == "units_per_metre":
            continue
        d = f.default
        text = ("on" if d else "off") if isinstance(d, bool) else ",".join(map(str, d)) if isinstance(d, tuple) \
            else str(d)
        assert overrides.parse([f"{f.name}={text}"]) == {f.name: d}


def cli(capsys, *args):
    """``hair_preview …`` in this process (refusals come before any file is read), as run_cli answers."""
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    return SimpleNamespace(returncode=code, stdout="", stderr=err)


@pytest.mark.parametrize("text, named", [
    ("dampng=1", "unknown simulation setting 'dampng' (choose from damping, global_stiffness"),
    ("damping=abc", "needs a number"),
    ("damping=", "needs a number"),
    ("damping", "expected NAME=VALUE"),
    ("=0.5", "expected NAME=VALUE"),
    ("damping=nan", "finite"),
    ("gravity=inf", "finite"),
    ("max_speed=1e300", "finite and within"),
    ("wind_seed=1e30", "whole number in 0.."),
    ("gravity_direction=0,-1", "needs 3 comma-separated numbers, got 2"),
    ("gravity_direction=0,0,-1,0", "needs 3 comma-separated numbers, got 4"),
    ("wind_direction=1,x,0", "needs 3 comma-separated numbers"),
    ("wind_direction=1,nan,0", "finite"),
    ("collisions=ture", "needs true/false, 1/0 or on/off"),
    ("local_iterations=2.5", "whole number"),
    ("wind_seed=-1", "whole number in 0.."),
    ("length_iterations=51", "0..50"),
    ("substeps=0", "1..32"),
    ("damping=1.5", "0..1"),
    ("gravity=-1", "0..10000"),
    ("max_speed=-1", "max_speed must be finite and >= 0"),
    ("units_per_metre=100", "comes from the scene"),
])
def test_bad_params_are_one_error_line_before_any_work(capsys, tmp_path, sideways, text, named):
    rep = tmp_path / "sim.json"
    res = cli(capsys, "simulate", sideways, "--frames", 2, "--report", rep, "--param", "damping=0.2", "--param", text)
    one_error_line(res, f"error: --param {text}: ", named)
    assert not rep.exists()


def test_a_param_with_a_line_break_stays_on_one_line(capsys, sideways):
    one_error_line(cli(capsys, "simulate", sideways, "--frames", 2, "--param", "damping=1\n2"),
                   "error: --param 'damping=1\\n2': needs a number")
