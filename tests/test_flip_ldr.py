"""The numpy LDR-FLIP (addon/metrics/flip_ldr.py) against NVIDIA's flip-evaluator on the suite's
renders (the golden frames, changed and against each other) and on synthetic pairs down to 1x1;
HAIR_PREVIEW_FLIP choosing between them; no NaN out of NaN frames; regress and report saying
which FLIP judged, and regress comparing with the numpy one where the package is missing."""
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from hair_preview.addon.jobs import regress
from hair_preview.addon.metrics import flip_implementation, flip_ldr, flip_map, image_error, srgb_composite
from hair_preview.addon.metrics.image_error import NUMPY_FLIP as NUMPY
from hair_preview.addon.metrics.flip_ldr import PPD, csf_filters, feature_filters, pixels_per_degree
from hair_preview.addon.files.atomic_write import staged_outputs
from helpers import run_cli

GOLDEN = Path(__file__).parent / "golden"

# Measured against flip-evaluator 1.7 (linux x64, numpy 1.26) over every pair below: the mean
# FLIP differs by at most 1.1e-5, the maps by at most 2.1e-5 on average and 2.2e-3 at one pixel.
# The largest pixels are where the colour difference is almost nothing but the features differ
# (next to the edges of the two-valued shadow maps, the moved black/white edge): there one float32
# rounding in the filtered colour, raised to 0.7 and then to 1 - feature, shows; both
# implementations are float32 and sum the taps in the same order, but not bit for bit. On the
# colour renders the largest pixel is 9e-5. Limits: about 5-10x the measured.
MEAN_LIMIT = 1e-4       # |mean FLIP - flip-evaluator's| (the issue asks for 1e-3)
MAP_LIMIT = 1e-4        # mean |per-pixel difference|
PIXEL_LIMIT = 5e-3      # max |per-pixel difference|


def reference_flip(reference, test):
    flip_evaluator = pytest.importorskip("flip_evaluator")
    error, _mean, _params = flip_evaluator.evaluate(np.ascontiguousarray(reference, np.float32),
                                                    np.ascontiguousarray(test, np.float32), "LDR",
                                                    applyMagma=False)
    return np.asarray(error, np.float32).reshape(np.shape(reference)[:2])


def assert_agrees(reference, test):
    want, got = reference_flip(reference, test), flip_ldr(reference, test)
    assert got.shape == want.shape and got.dtype == np.float32 and np.isfinite(got).all()
    assert abs(float(got.mean()) - float(want.mean())) <= MEAN_LIMIT, (got.mean(), want.mean())
    difference = np.abs(got - want)
    assert float(difference.mean()) <= MAP_LIMIT and float(difference.max()) <= PIXEL_LIMIT, \
        (difference.mean(), difference.max())
    return got


# -- the suite's renders ---------------------------------------------------------------------
def golden_frames() -> dict:
    return {p.stem: np.load(p)["color"].astype(np.float32) for p in sorted(GOLDEN.glob("*.npz"))}


def shifted(frame, dy, dx):
    """The frame moved by (dy, dx) pixels, the edge row or column repeated."""
    h, w = frame.shape[:2]
    rows = np.clip(np.arange(h) - dy, 0, h - 1)
    cols = np.clip(np.arange(w) - dx, 0, w - 1)
    return frame[rows][:, cols]


def blurred(frame):
    """A 3x3 box blur (edges repeated)."""
    padded = np.pad(frame, ((1, 1), (1, 1), (0, 0)), mode="edge")
    h, w = frame.shape[:2]
    return sum(padded[y:y + h, x:x + w] for y in range(3) for x in range(3)) / 9.0


def variants(frame, seed):
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, 0.03, frame.shape).astype(np.float32)
    noise[..., 3] = 0.0
    return {"darker": frame * np.float32(0.85), "shifted": shifted(frame, 0, 1), "shifted_diag": shifted(frame, 2, -1),
            "blurred": blurred(frame), "noised": np.clip(frame + noise, 0.0, None),
            "tinted": frame * np.array([1.0, 0.9, 1.1, 1.0], np.float32)}


def golden_pairs():
    frames = golden_frames()
    assert len(frames) >= 3, "tests/golden holds the renders these pairs are made of"
    pairs = []
    for seed, (name, frame) in enumerate(frames.items()):
        pairs += [(f"{name}-{kind}", frame, other) for kind, other in variants(frame, seed).items()]
    names = sorted(frames)
    pairs += [(f"{a}-vs-{b}", frames[a], frames[b]) for i, a in enumerate(names) for b in names[i + 1:]
              if frames[a].shape == frames[b].shape]
    return pairs


@pytest.mark.parametrize("background", [(1.0, 1.0, 1.0), (0.0, 0.0, 0.0)], ids=["white", "black"])
def test_agrees_with_flip_evaluator_on_the_golden_renders(background):
    for name, reference, test in golden_pairs():
        ref, got = srgb_composite(reference, background), srgb_composite(test, background)
        errors = assert_agrees(ref, got)
        assert errors.mean() > 0.0, name


def test_the_golden_shadow_maps_agree_too():
    """The golden frames' shadow AOVs, a grey image each, against one another and moved."""
    shadows = {p.stem: np.load(p)["shadow"].astype(np.float32) for p in sorted(GOLDEN.glob("*.npz"))}
    grey = {k: np.repeat(v[..., None], 3, axis=-1) for k, v in shadows.items()}
    names = sorted(grey)
    for a in names:
        assert_agrees(grey[a], shifted(grey[a], 1, 0))
        for b in names:
            if a < b and grey[a].shape == grey[b].shape:
                assert_agrees(grey[a], grey[b])


# -- synthetic pairs -------------------------------------------------------------------------
def _rng(seed=0):
    return np.random.default_rng(seed)


def isoluminant(rgb_linear, delta):
    """A linear colour moved along ``delta`` less its luminance (Y of XYZ): a colour-only change."""
    weights = np.array([0.2126, 0.7152, 0.0722])
    delta = np.asarray(delta, np.float64)
    delta = delta - weights * (delta @ weights) / (weights @ weights)
    return rgb_linear + delta


def to_srgb(linear):
    linear = np.clip(linear, 0.0, 1.0)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055).astype(np.float32)


def synthetic_pairs():
    rng = _rng()
    edge = np.zeros((40, 64, 3), np.float32)
    edge[:, 32:] = 1.0
    edge_moved = np.zeros_like(edge)
    edge_moved[:, 33:] = 1.0
    soft = np.cumsum(np.cumsum(rng.random((90, 160, 3)), 0), 1)
    soft = (soft / soft.max()).astype(np.float32)
    grey = np.full((33, 47, 3), 0.35)
    shifted_colour = isoluminant(grey, (0.08, -0.02, 0.05))
    spot = grey.copy()
    spot[16, 23] = isoluminant(grey[16, 23], (0.0, 0.1, -0.2))
    return {
        "black-vs-white": (np.zeros((24, 36, 3)), np.ones((24, 36, 3))),
        "edge-moved-one-pixel": (edge, edge_moved),
        "noise": (rng.random((60, 80, 3)), rng.random((60, 80, 3))),
        "smooth-plus-noise": (soft, np.clip(soft + rng.normal(0.0, 0.04, soft.shape), 0.0, 1.0)),
        "colour-only": (to_srgb(grey), to_srgb(shifted_colour)),
        "colour-only-one-pixel": (to_srgb(grey), to_srgb(spot)),
        "1x1": (rng.random((1, 1, 3)), rng.random((1, 1, 3))),
        "3x5": (rng.random((3, 5, 3)), rng.random((3, 5, 3))),
        "1x40": (rng.random((1, 40, 3)), rng.random((1, 40, 3))),
        "40x1": (rng.random((40, 1, 3)), rng.random((40, 1, 3))),
        "7x200": (rng.random((7, 200, 3)), rng.random((7, 200, 3))),
        "201x13": (soft[:, :13].repeat(3, axis=0)[:201], rng.random((201, 13, 3))),
        "out-of-range": (rng.normal(0.5, 0.6, (20, 30, 3)), rng.normal(0.5, 0.6, (20, 30, 3))),
    }


@pytest.mark.parametrize("name", sorted(synthetic_pairs()))
def test_agrees_with_flip_evaluator_on_synthetic_pairs(name):
    reference, test = synthetic_pairs()[name]
    assert_agrees(reference, test)


def test_identical_images_score_zero():
    rng = _rng(1)
    for shape in ((1, 1, 3), (3, 5, 3), (64, 48, 3)):
        image = rng.random(shape).astype(np.float32)
        assert not flip_ldr(image, image.copy()).any()
    assert flip_ldr(np.zeros((0, 4, 3)), np.zeros((0, 4, 3))).shape == (0, 4)


def test_what_the_figures_say_they_are():
    black, white = np.zeros((16, 16, 3)), np.ones((16, 16, 3))
    assert flip_ldr(black, white).mean() == pytest.approx(0.9674, abs=1e-4)     # flip-evaluator: 0.967388
    edge, moved = synthetic_pairs()["edge-moved-one-pixel"]
    errors = flip_ldr(edge, moved)
    assert errors[:, 32].min() > 0.5 and errors[:, :16].max() == 0.0 and errors[:, 50:].max() == 0.0
    assert PPD == pytest.approx(67.0206, abs=1e-4) and pixels_per_degree(0.7, 3840, 0.7) == PPD
    assert csf_filters().shape == (4, 21) and feature_filters().shape == (3, 19)
    np.testing.assert_allclose(csf_filters()[:2].sum(axis=1), 1.0)
    assert np.hypot(*csf_filters()[2:].sum(axis=1)) == pytest.approx(1.0)      # the 2D blue-yellow sums to 1
    derivatives = feature_filters()[1:]
    np.testing.assert_allclose(np.where(derivatives > 0, derivatives, 0).sum(axis=1), 1.0)
    np.testing.assert_allclose(np.where(derivatives < 0, derivatives, 0).sum(axis=1), -1.0)
    with pytest.raises(ValueError, match="one size"):
        flip_ldr(black, white[:8])
    with pytest.raises(ValueError, match="pixels per degree"):
        flip_ldr(black, white, ppd=0.0)


def test_nan_and_infinity_in_give_finite_errors(monkeypatch):
    monkeypatch.setenv("HAIR_PREVIEW_FLIP", "numpy")
    rng = _rng(2)
    frame = rng.random((20, 30, 4)).astype(np.float32)
    frame[..., 3] = 1.0
    broken = frame.copy()
    broken[3, 4] = np.nan
    broken[5:8, 10] = (np.inf, -np.inf, np.nan, 1.0)
    broken[9, 9, 3] = np.nan
    for a, b in ((frame, broken), (broken, frame), (broken, broken)):
        error, errors = image_error(a, b)
        assert np.isfinite(errors).all() and math.isfinite(error.mean_flip) and 0.0 <= error.mean_flip <= 1.0
    raw = rng.random((10, 12, 3))
    raw[0, 0], raw[1, 1], raw[2, 2] = np.nan, np.inf, -np.inf
    assert np.isfinite(flip_ldr(raw, rng.random((10, 12, 3)))).all()
    assert np.isfinite(flip_ldr(np.full((4, 4, 3), np.nan), np.full((4, 4, 3), np.inf))).all()


# -- choosing the implementation -------------------------------------------------------------
class _Refusing:
    """A flip_evaluator stand-in that fails the test when asked."""

    @staticmethod
    def evaluate(*_args, **_kwargs):
        raise AssertionError("flip-evaluator ran")


def test_hair_preview_flip_numpy_takes_the_numpy_path(monkeypatch):
    frame = _rng(3).random((24, 32, 4)).astype(np.float32)
    other = np.clip(frame + 0.1, 0.0, 1.0)
    monkeypatch.setitem(sys.modules, "flip_evaluator", _Refusing)
    monkeypatch.setenv("HAIR_PREVIEW_FLIP", "numpy")
    assert flip_implementation() == NUMPY == "numpy LDR-FLIP (addon.metrics.flip_ldr)"
    np.testing.assert_array_equal(flip_map(frame, other), flip_ldr(srgb_composite(frame), srgb_composite(other)))
    monkeypatch.setenv("HAIR_PREVIEW_FLIP", "")
    assert flip_implementation().startswith("flip-evaluator")
    with pytest.raises(AssertionError, match="flip-evaluator ran"):
        flip_map(frame, other)


def test_without_the_package_the_numpy_flip_runs(monkeypatch):
    monkeypatch.setitem(sys.modules, "flip_evaluator", None)     # import flip_evaluator fails
    monkeypatch.delenv("HAIR_PREVIEW_FLIP", raising=False)
    assert flip_implementation() == NUMPY
    frame = _rng(4).random((8, 8, 4)).astype(np.float32)
    assert flip_map(frame, frame * 0.5).mean() > 0.0
    monkeypatch.setenv("HAIR_PREVIEW_FLIP", "flip-evaluator")                 # insisting on it
    with pytest.raises(ImportError, match="pip install flip-evaluator"):
        flip_map(frame, frame)
    monkeypatch.setenv("HAIR_PREVIEW_FLIP", "numpie")
    with pytest.raises(ValueError, match="HAIR_PREVIEW_FLIP"):
        flip_implementation()


def test_the_package_is_named_with_its_version(monkeypatch):
    pytest.importorskip("flip_evaluator")
    from importlib import metadata
    monkeypatch.delenv("HAIR_PREVIEW_FLIP", raising=False)
    assert flip_implementation() == f"flip-evaluator {metadata.version('flip-evaluator')}"


# -- regress and report say which FLIP judged --------------------------------------------------
def _result(index, count, implementation="absent", compared=True):
    shot = {"name": f"Camera.{index:06d}", "camera": "Camera", "frame": index, "passed": True,
            "mean_flip": 0.0 if compared else None, "share_above": 0.0 if compared else None, "reason": ""}
    result = {"version": regress.RESULT_VERSION, "scene": "groom.blend", "baseline": "base",
              "thresholds": {"flip": 0.05, "pixel": 0.01, "level": 0.1}, "tier": "4.3", "renderer": "llvmpipe",
              "out": "out", "shard": [index, count], "shots": [shot], "seconds": 1.0}
    if implementation != "absent":
        result["flip_implementation"] = implementation
    return result


def test_merge_keeps_the_flip_the_shards_agree_on_else_lists_them():
    paths = ["a.json", "b.json", "c.json"]
    same = [_result(i, 3, "flip-evaluator 1.7") for i in (1, 2, 3)]
    assert regress.merge(same, paths)["flip_implementation"] == "flip-evaluator 1.7"
    mixed = [_result(1, 3, "flip-evaluator 1.7"), _result(2, 3, NUMPY), _result(3, 3, None)]
    merged = regress.merge(mixed, paths)
    assert merged["flip_implementation"] == sorted(["flip-evaluator 1.7", NUMPY])
    assert "FLIP by flip-evaluator 1.7, numpy LDR-FLIP" in regress.summary_html(merged, "out", "page.html")
    lists = regress.merged_flip([merged, _result(2, 2, "flip-evaluator 1.6.0.1")])   # a list among them
    assert lists == sorted(["flip-evaluator 1.6.0.1", "flip-evaluator 1.7", NUMPY])
    assert regress.merge([_result(1, 1)], ["old.json"])["flip_implementation"] is None     # before the key


def test_a_run_records_the_flip_that_judged_it(monkeypatch, tmp_path):
    monkeypatch.setenv("HAIR_PREVIEW_FLIP", "numpy")
    for compared, expected in ((True, NUMPY), (False, None)):
        path, page = tmp_path / f"{compared}.json", tmp_path / f"{compared}.html"
        with staged_outputs() as batch:
            regress.write_outputs(_result(1, 1, compared=compared), batch, str(path), None, str(page))
        assert json.loads(path.read_text())["flip_implementation"] == expected
        assert f"FLIP by {expected or 'none recorded'}" in page.read_text()


def test_regress_compares_with_the_numpy_flip_where_flip_evaluator_is_missing(tmp_path):
    """The whole verb in a fresh process told to use numpy (as on Python 3.14): a rerun passes
    with FLIP 0, a changed frame fails, and RESULT.json says which FLIP judged."""
    from test_regress import SIZE, make_scene
    blend, red = make_scene(tmp_path / "groom.blend"), make_scene(tmp_path / "red.blend", "red")
    shots = ["--frame", "1", "--camera", "Camera"]
    env = {"HAIR_PREVIEW_FLIP": "numpy"}
    base = tmp_path / "base"
    res = run_cli("regress", blend, "--baseline", base, "--update", *shots, *SIZE, "--out", tmp_path / "u",
                  env=env, timeout=600)
    assert res.returncode == 0, res.stderr
    for scene, status in ((blend, 0), (red, 1)):
        result = tmp_path / f"{status}.json"
        res = run_cli("regress", scene, "--baseline", base, *shots, *SIZE, "--result", result,
                      "--out", tmp_path / f"o{status}", env=env, timeout=600)
        assert res.returncode == status, res.stdout + res.stderr
        written = json.loads(result.read_text())
        assert written["flip_implementation"] == NUMPY
        (shot,) = written["shots"]
        assert shot["passed"] == (status == 0) and (shot["mean_flip"] == 0.0) == (status == 0), shot
