"""Test helpers shared by several test files: small hair, the CLI runner."""
import os
import subprocess
import sys

import numpy as np

from hair_preview.addon.strands import StrandSet

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(os.path.dirname(REPO), "shared", "data", "tressfx")

# What each platform's zip bundles, as (wheel's package, Python tag): every Python its Blenders
# run where PyPI has the wheel. flip-evaluator has no cp314 wheel (numpy's FLIP runs there), and
# macOS x64 no moderngl for cp314, so that zip leaves Python 3.14 out.
_FULL = {(package, python) for package in ("moderngl", "glcontext", "openexr") for python in ("cp311", "cp313", "cp314")}
_FLIP = {("flip_evaluator", python) for python in ("cp311", "cp313")}
BUNDLED_WHEELS = {"linux-x64": _FULL | _FLIP, "windows-x64": _FULL | _FLIP, "macos-arm64": _FULL | _FLIP,
                  "macos-x64": {(p, py) for p, py in _FULL | _FLIP if py != "cp314"}}
MAX_ZIP_BYTES = 25 * 1024 * 1024


def random_strands(n_strands=50, seed=0, min_points=2, max_points=12, attributes=True) -> StrandSet:
    rng = np.random.default_rng(seed)
    counts = rng.integers(min_points, max_points + 1, n_strands)
    n = int(counts.sum())
    arrays = {}
    if attributes:
        arrays = dict(thickness=rng.uniform(1e-4, 1e-3, n), transparency=rng.uniform(0, 0.5, n),
                      color=rng.uniform(0, 1, (n, 3)))
    return StrandSet.from_counts(rng.normal(size=(n, 3)), counts, **arrays)


def uniform_strands(strands=40, n=8, seed=1) -> StrandSet:
    """Strands of one count: random walks with per-strand thickness and UV, per-point colour and transparency."""
    rng = np.random.default_rng(seed)
    points = np.cumsum(rng.normal(size=(strands, n, 3)), axis=1).reshape(-1, 3)
    uv = np.repeat(rng.uniform(0, 1, (strands, 2)), n, axis=0)
    return StrandSet.from_counts(points, n, thickness=np.repeat(rng.uniform(0.01, 0.05, strands), n),
                                 color=rng.uniform(0, 1, (strands * n, 3)),
                                 transparency=rng.uniform(0, 0.5, strands * n), uv=uv)


def run_cli(*args, timeout=300, env=None):
    """Run ``python -m hair_preview`` in a fresh process (``env``: variables over this one's)."""
    return subprocess.run([sys.executable, "-m", "hair_preview", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=REPO,
                          env=None if env is None else {**os.environ, **env})


def one_error_line(res, *parts):
    """Status 2 and one stderr line, ``error: …``, holding every part; returns the line."""
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    for part in parts:
        assert str(part) in lines[0], lines[0]
    return lines[0]
