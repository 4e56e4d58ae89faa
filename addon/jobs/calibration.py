"""A report's calibration.json read back (``render --lod-thresholds``): the LoD thresholds
it found, checked, and laid over the defaults, the scene's or an object's."""
from __future__ import annotations

import json

from ..files import safe_input
from ..strands import HairError

LOD_THRESHOLD_KEYS = ("lod_volume_px", "lod_raster_px")
SHARE_RULE_KEY = "lod_strands_per_px"   # the thinned tier's rule (0: the tier off)
MAX_LOD_PX = 1e6      # a projected size in pixels: 100 times the largest render, and no more
MAX_PER_PX = 1024.0   # strands across a pixel


def lod_thresholds(path: str | None) -> dict:
    """``lod_raster_px``, ``lod_volume_px`` and ``lod_strands_per_px`` from a report's
    calibration.json (those it found), checked alike for every input: an object holding at
    least one of the thresholds, each a number of pixels in [0, MAX_LOD_PX] or null, not both
    null; the share rule in [0, MAX_PER_PX] or null or absent (a calibration from before
    the thinned tier)."""
    if path is None:
        return {}
    found = safe_input.read_json(path, "a report's calibration.json", 1 << 20)
    if not isinstance(found, dict):
        kind = {list: "a list", str: "a string"}.get(type(found)) or json.dumps(found)
        raise HairError(f"expected a report's calibration.json (an object), found {kind}", path)
    if not any(key in found for key in LOD_THRESHOLD_KEYS):
        raise HairError("holds neither lod_volume_px nor lod_raster_px: not a report's calibration.json", path)
    values = {}
    for key in LOD_THRESHOLD_KEYS:
        value = safe_input.json_value(found, key, (int, float), path, 0.0, MAX_LOD_PX, required=False)
        if value is not None:
            values[key] = float(value)
    if not values:
        raise HairError("the report found no LoD thresholds (both are null): nothing to apply; render "
                        "without --lod-thresholds", path)
    with_lod_thresholds(values, 0.0, MAX_LOD_PX, path, "")
    rule = safe_input.json_value(found, SHARE_RULE_KEY, (int, float), path, 0.0, MAX_PER_PX, required=False)
    if rule is not None:
        values[SHARE_RULE_KEY] = float(rule)
    return values


def with_lod_thresholds(values: dict, volume_px: float, raster_px: float, path: str | None, what: str) -> dict:
    """The thresholds ``values`` (from ``lod_thresholds``) over ``volume_px`` / ``raster_px``
    (``what``'s: the default's, an object's), refused naming ``path`` unless the volume's stays
    below the strands'."""
    merged = {"lod_volume_px": float(volume_px), "lod_raster_px": float(raster_px), **values}
    if not merged["lod_volume_px"] < merged["lod_raster_px"]:
        given = [key for key in LOD_THRESHOLD_KEYS if key not in values]
        meets = f" ({what} {given[0]})" if given and what else ""
        raise HairError(f"lod_volume_px {merged['lod_volume_px']:g} is at or above lod_raster_px "
                        f"{merged['lod_raster_px']:g}{meets}: the volume must stop below where the strands start",
                        path)
    return merged
