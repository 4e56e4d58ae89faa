"""The tone a viewer compares when a far object switches level of detail.

A volume cannot show single strands, so a per-pixel difference against the strands mostly
measures strand detail. Averaging both images over small blocks first leaves what a LoD switch
would show -- brightness and colour -- and the sRGB encoding weighs it as the eye does.
"""
from __future__ import annotations

import numpy as np


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear [0, 1] colour to the sRGB transfer curve (values outside are clamped)."""
    a = np.clip(np.nan_to_num(linear, nan=0.0), 0.0, 1.0)
    return np.where(a <= 0.0031308, 12.92 * a, 1.055 * np.power(a, 1.0 / 2.4) - 0.055)


def block_tone_error(reference: np.ndarray, test: np.ndarray, block: int = 4,
                     alpha_floor: float = 0.01) -> float:
    """Mean |difference| of the sRGB-encoded premultiplied colours of two (H, W, 4) images in
    block x block means, over the blocks where either image has hair (alpha above
    ``alpha_floor`` in any pixel of the block); 0 when neither has any."""
    if reference.shape != test.shape or reference.ndim != 3 or reference.shape[2] < 4:
        raise ValueError(f"expected two (H, W, 4) images of one shape, got {reference.shape} and {test.shape}")
    b = max(int(block), 1)
    h, w = reference.shape[0] // b * b, reference.shape[1] // b * b
    if h == 0 or w == 0:
        return 0.0

    def blocks(a):
        return a[:h, :w].reshape(h // b, b, w // b, b, -1).mean(axis=(1, 3))
    hair = (reference[..., 3] > alpha_floor) | (test[..., 3] > alpha_floor)
    covered = blocks(hair[..., None].astype(np.float32))[..., 0] > 0
    if not covered.any():
        return 0.0
    diff = np.abs(blocks(srgb_encode(reference[..., :3])) - blocks(srgb_encode(test[..., :3])))
    return float(diff[covered].mean())
