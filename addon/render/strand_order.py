"""The fixed strand order of the thinned level of detail: any prefix of it is an even subset
of the groom, so drawing a share p of the strands draws the first ceil(p N) and a new share
needs no new upload (TressFX shuffles its strands at load for the same reason).

A shuffle gives a random subset, whose density clumps by Poisson noise (a 5 % prefix of 20k
strands: about ±10 % per scalp region). Here the strands are sorted along a Morton curve
through their roots, and the rank of each along that curve is bit-reversed (a van der Corput
sequence, digitally shifted by a seeded mask): a prefix of any length then takes strands
evenly spaced along the curve, hence evenly over the scalp, guides and follow hairs alike
(they are ordered by where they grow, not by how they were made). Integer arithmetic only:
the same order on every run, platform and numpy version."""
from __future__ import annotations

import numpy as np

MORTON_BITS = 10                        # bits per axis of the quantized root position
SEED_MIX = 0x9E3779B97F4A7C15          # 2^64 / golden ratio: spreads consecutive seeds


def _spread_bits(q: np.ndarray) -> np.ndarray:
    """The 10 low bits of each value spread to every third bit (the Morton interleave)."""
    x = q.astype(np.uint64) & np.uint64(0x3FF)
    for shift, mask in ((16, 0x030000FF), (8, 0x0300F00F), (4, 0x030C30C3), (2, 0x09249249)):
        x = (x | (x << np.uint64(shift))) & np.uint64(mask)
    return x


def _bit_reverse(values: np.ndarray, bits: int) -> np.ndarray:
    out = np.zeros(values.shape, np.uint64)
    v = values.astype(np.uint64)
    for _ in range(bits):
        out = (out << np.uint64(1)) | (v & np.uint64(1))
        v >>= np.uint64(1)
    return out


def _seed_mask(seed: int, bits: int) -> np.uint64:
    """A digital shift of ``bits`` bits from the seed (XOR keeps the prefixes even)."""
    return np.uint64((((seed & 0xFFFFFFFF) * SEED_MIX) & (2 ** 64 - 1)) >> (64 - bits))


def strand_order(roots: np.ndarray, seed: int = 0) -> np.ndarray:
    """The drawing order (int64 strand indices, a permutation) of strands rooted at ``roots``
    (N, 3): every prefix an even subset of the groom."""
    roots = np.asarray(roots, np.float64).reshape(-1, 3)
    n = len(roots)
    if n < 2:
        return np.arange(n, dtype=np.int64)
    lo, hi = roots.min(axis=0), roots.max(axis=0)
    extent = np.where(hi - lo > 0.0, hi - lo, 1.0)
    top = (1 << MORTON_BITS) - 1
    q = np.clip(((roots - lo) / extent * top).round(), 0, top).astype(np.uint64)
    code = _spread_bits(q[:, 0]) | (_spread_bits(q[:, 1]) << np.uint64(1)) | (_spread_bits(q[:, 2]) << np.uint64(2))
    along_curve = np.argsort(code, kind="stable")
    bits = int(n - 1).bit_length()
    keys = _bit_reverse(np.arange(n, dtype=np.uint64), bits) ^ _seed_mask(seed, bits)
    return along_curve[np.argsort(keys, kind="stable")].astype(np.int64)


def ranks(order: np.ndarray) -> np.ndarray:
    """Each strand's position in ``order``, as the fraction (rank + 0.5) / N the shaders fade by."""
    n = len(order)
    out = np.empty(n, np.float32)
    out[order] = (np.arange(n, dtype=np.float64) + 0.5) / max(n, 1)
    return out
