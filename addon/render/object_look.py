"""What may differ between the hair objects of one frame: colours, highlights, strand width,
level of detail, grid size and shadows. A HairObject without a look takes the frame's
Settings (``ObjectLook.of``); every other knob (shadows on/off, map size, PCF, AO, the
transparency mode, coverage AA) is the frame's, because one pass draws every object into one
shadow atlas, one set of fragment lists and one AO setting.

Defaults are Settings' own, so the one source for each number stays settings.py.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .lod import LODS
from .settings import Settings, SettingsError, check_thinning, colour

SETTINGS_NAMES = {"base_color": "default_color", "strand_diameter": "default_thickness"}
OWN_FIELDS = ("lod", "shadows")      # the object's alone: not in Settings (Settings.lod is the frame's)
COLOURS = ("base_color", "primary_tint", "secondary_tint")
NON_NEGATIVE = ("primary_exponent", "secondary_exponent", "min_width_px", "strand_diameter")


@dataclass(frozen=True)
class ObjectLook:
    base_color: tuple = Settings.default_color          # linear RGB where the strands carry no colour
    primary_shift: float = Settings.primary_shift       # toward the tip
    primary_exponent: float = Settings.primary_exponent
    primary_strength: float = Settings.primary_strength
    primary_tint: tuple = Settings.primary_tint         # times the light's colour
    secondary_shift: float = Settings.secondary_shift   # toward the root
    secondary_exponent: float = Settings.secondary_exponent
    secondary_strength: float = Settings.secondary_strength
    secondary_tint: tuple = Settings.secondary_tint     # times the hair's colour
    min_width_px: float = Settings.min_width_px         # strands are drawn at least this wide
    strand_diameter: float = Settings.default_thickness  # where the strands carry no thickness
    lod: str = "auto"                                    # auto: the frame's Settings.lod decides
    lod_raster_px: float = Settings.lod_raster_px
    lod_volume_px: float = Settings.lod_volume_px
    lod_strands_per_px: float = Settings.lod_strands_per_px       # the thinned tier's share rule (thinning.py)
    lod_min_share: float = Settings.lod_min_share
    volume_resolution: int = Settings.volume_resolution  # 0: from the size on screen
    shadows: bool = True                                 # casts into and reads the deep shadow maps

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        for f in fields(self):
            if f.name in COLOURS:
                put(f.name, colour(getattr(self, f.name), f"ObjectLook.{f.name}"))
            elif f.type == "float":
                value = float(getattr(self, f.name))
                if not np.isfinite(value):
                    raise SettingsError(f"ObjectLook.{f.name} must be finite, got {value}")
                put(f.name, value)
        for name in NON_NEGATIVE:
            if getattr(self, name) < 0.0:
                raise SettingsError(f"ObjectLook.{name} must be >= 0, got {getattr(self, name)}")
        if self.lod not in LODS:
            raise SettingsError(f"ObjectLook.lod must be raster, thinned, volume or auto, not {self.lod!r}")
        if not 0.0 <= self.lod_volume_px < self.lod_raster_px:
            raise SettingsError("ObjectLook.lod_volume_px must be >= 0 and below lod_raster_px")
        check_thinning(self, "ObjectLook")
        put("volume_resolution", int(self.volume_resolution))
        if self.volume_resolution and not 32 <= self.volume_resolution <= 512:
            raise SettingsError(f"ObjectLook.volume_resolution must be 0 (auto) or 32..512, "
                                f"not {self.volume_resolution}")
        put("shadows", bool(self.shadows))

    @classmethod
    def of(cls, settings: Settings) -> "ObjectLook":
        """The look every object of a frame drawn with ``settings`` alone has."""
        return cls(**{f.name: getattr(settings, SETTINGS_NAMES.get(f.name, f.name))
                      for f in fields(cls) if f.name not in OWN_FIELDS})


def volume_colour(strands, look: ObjectLook) -> tuple:
    """The volume's one hair colour for a StrandSet: the strands' mean, or the look's base colour."""
    if strands.color is None or not strands.point_count:
        return tuple(look.base_color)
    return tuple(float(c) for c in strands.color.mean(axis=0))
