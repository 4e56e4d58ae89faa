"""How far a render is from its reference, the figures the quality report and the benchmarks
give: mean FLIP (NVIDIA's perceptual metric, LDR, on the sRGB encoding of each frame composited
over one fixed background), RMSE and PSNR on that composite's linear RGB, and the share of
pixels whose FLIP is above a level. Frames are (H, W, 4) linear premultiplied RGBA.

FLIP is NVIDIA's ``flip-evaluator`` package where this Python has it (the extension bundles its
wheels where PyPI has them), and LDR-FLIP in numpy (flip_ldr.py, the same metric to float
rounding) where it does not: Python 3.14, macOS x64 without a 1.7 wheel. The environment variable
HAIR_PREVIEW_FLIP chooses: ``numpy`` always takes the numpy one, ``flip-evaluator`` insists on
the package (ImportError without it), unset or empty takes the package when it imports.
``flip_implementation()`` names the one that runs, for the records that regress and report write."""
from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from importlib import metadata

import numpy as np

from .flip_ldr import flip_ldr
from .tone import srgb_encode

BACKGROUND = (1.0, 1.0, 1.0)   # white: coverage errors show, as over a light studio backdrop
FLIP_LEVEL = 0.1               # the share_above default: a difference most viewers notice
MAX_PSNR_DB = 100.0            # identical frames: a finite cap, JSON holds no infinity
FLIP_CHOICE = "HAIR_PREVIEW_FLIP"
NUMPY_FLIP = "numpy LDR-FLIP (addon.metrics.flip_ldr)"


@dataclass(frozen=True)
class ImageError:
    mean_flip: float
    rmse: float
    psnr: float                 # dB, at most MAX_PSNR_DB
    share_above: float          # of pixels with FLIP above ``level``
    level: float

    def as_dict(self) -> dict:
        return {k: round(v, 6) for k, v in asdict(self).items()}


def composite(frame: np.ndarray, background=BACKGROUND) -> np.ndarray:
    """Linear RGB of the premultiplied frame "over" the background; NaN counts as black."""
    rgba = np.nan_to_num(np.asarray(frame, np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    if rgba.ndim != 3 or rgba.shape[2] != 4:
        raise ValueError(f"expected an (H, W, 4) frame, got {rgba.shape}")
    alpha = np.clip(rgba[..., 3:4], 0.0, 1.0)
    return rgba[..., :3] + np.asarray(background, np.float64) * (1.0 - alpha)


def srgb_composite(frame: np.ndarray, background=BACKGROUND) -> np.ndarray:
    """The frame as the metric sees it: sRGB of its composite over the background, float32."""
    return srgb_encode(composite(frame, background)).astype(np.float32)


def _flip_evaluator():
    """The flip_evaluator module, or None for the numpy FLIP (HAIR_PREVIEW_FLIP=numpy, or no
    package and no insisting on it)."""
    choice = os.environ.get(FLIP_CHOICE, "").strip().lower()
    if choice not in ("", "numpy", "flip-evaluator"):
        raise ValueError(f"{FLIP_CHOICE}={choice!r}: expected numpy, flip-evaluator or nothing")
    if choice == "numpy":
        return None
    try:
        import flip_evaluator
    except ImportError:
        if choice:
            raise ImportError(f"{FLIP_CHOICE}=flip-evaluator, but this Python has no flip-evaluator "
                              "(pip install flip-evaluator)") from None
        return None
    return flip_evaluator


def flip_implementation() -> str:
    """Which FLIP ``flip_map`` runs: "flip-evaluator 1.7" (its version where the package's
    metadata says it), or NUMPY_FLIP."""
    if _flip_evaluator() is None:
        return NUMPY_FLIP
    try:
        return f"flip-evaluator {metadata.version('flip-evaluator')}"
    except metadata.PackageNotFoundError:
        return "flip-evaluator"


def flip_map(reference: np.ndarray, test: np.ndarray, background=BACKGROUND) -> np.ndarray:
    """Per-pixel FLIP (H, W) of the two frames' sRGB composites (flip_implementation() says by
    which)."""
    ref, got = srgb_composite(reference, background), srgb_composite(test, background)
    package = _flip_evaluator()
    if package is None:
        return flip_ldr(ref, got)
    error, _mean, _params = package.evaluate(ref, got, "LDR", applyMagma=False)
    return np.asarray(error, np.float32).reshape(ref.shape[:2])


def image_error(reference: np.ndarray, test: np.ndarray, background=BACKGROUND,
                level: float = FLIP_LEVEL) -> tuple:
    """(ImageError, FLIP map) of ``test`` against ``reference`` (same shape)."""
    if np.shape(reference) != np.shape(test):
        raise ValueError(f"frames differ in shape: {np.shape(reference)} and {np.shape(test)}")
    errors = flip_map(reference, test, background)
    diff = composite(reference, background) - composite(test, background)
    mse = float(np.mean(diff * diff)) if diff.size else 0.0
    psnr = MAX_PSNR_DB if mse <= 10.0 ** (-MAX_PSNR_DB / 10.0) else min(10.0 * math.log10(1.0 / mse), MAX_PSNR_DB)
    return ImageError(float(errors.mean()) if errors.size else 0.0, math.sqrt(mse), psnr,
                      float(np.mean(errors > level)) if errors.size else 0.0, float(level)), errors


def downsample(frame: np.ndarray, factor: int) -> np.ndarray:
    """A frame rendered ``factor`` times larger per side, box-filtered to its own size (the
    premultiplied colour averages exactly as coverage does)."""
    f = int(factor)
    h, w = frame.shape[0] // f, frame.shape[1] // f
    return np.asarray(frame[:h * f, :w * f], np.float64).reshape(h, f, w, f, -1).mean(axis=(1, 3)).astype(np.float32)
