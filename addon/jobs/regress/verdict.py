"""The verdict per shot (mean FLIP, the share of pixels above a FLIP level) and its pictures."""
from __future__ import annotations

import math
import os

import numpy as np

from ...metrics import image_error, srgb_composite
from ..png_file import error_colours, png_bytes
from .plan import FAILURES, Shot, THUMBS, THUMB_WIDTH, Thresholds


def thumbnail(image: np.ndarray, width: int = THUMB_WIDTH) -> np.ndarray:
    step = max(int(math.ceil(image.shape[1] / width)), 1)
    h, w = image.shape[0] // step * step, image.shape[1] // step * step
    if not h or not w:
        return image
    return image[:h, :w].reshape(h // step, step, w // step, step, -1).mean(axis=(1, 3))


def judge(shot: Shot, baseline: np.ndarray, image: np.ndarray, limits: Thresholds) -> tuple:
    """(row, FLIP map or None): the row says pass or fail with the figures; a frame of
    another size fails without a map."""
    row = {"name": shot.name, "camera": shot.camera, "frame": shot.frame}
    if baseline.shape != image.shape:
        return {**row, "passed": False, "mean_flip": None, "share_above": None,
                "reason": f"size {image.shape[1]}x{image.shape[0]} against the baseline's "
                          f"{baseline.shape[1]}x{baseline.shape[0]}"}, None
    error, errors = image_error(baseline, image, level=limits.level)
    passed = error.mean_flip <= limits.flip and error.share_above <= limits.pixel
    reason = "" if passed else (f"mean FLIP {error.mean_flip:.5f} (limit {limits.flip:g}), "
                                f"{100 * error.share_above:.3f} % of pixels above FLIP {limits.level:g} "
                                f"(limit {100 * limits.pixel:g} %)")
    return {**row, "passed": bool(passed), "mean_flip": round(error.mean_flip, 6),
            "share_above": round(error.share_above, 6), "reason": reason}, errors


def shot_pictures(out: str, batch, shot: Shot, image: np.ndarray, baseline, errors) -> dict:
    """Staged PNGs: every shot's thumbnail; for a failure its FLIP map and baseline | new |
    error side by side. Paths relative to ``out``."""
    files = {"thumbnail": os.path.join(THUMBS, shot.name + ".png")}
    shown = srgb_composite(image)
    pictures = [(files["thumbnail"], thumbnail(shown))]
    if errors is not None:
        files["flip_map"] = os.path.join(FAILURES, shot.name + "_flip.png")
        files["side_by_side"] = os.path.join(FAILURES, shot.name + "_side.png")
        pictures += [(files["flip_map"], error_colours(errors)),
                     (files["side_by_side"],
                      np.concatenate([srgb_composite(baseline), shown, error_colours(errors)], axis=1))]
    for rel, picture in pictures:
        path = os.path.join(out, rel)
        batch.folder(os.path.dirname(path), "--out")      # removed again should the run fail
        with open(batch.add(path, ".png", "--out"), "wb") as handle:
            handle.write(png_bytes(picture))
    return files


# -- results ---------------------------------------------------------------------------------
def exit_status(result: dict) -> int:
    return 0 if all(r["passed"] for r in result["shots"]) else 1
