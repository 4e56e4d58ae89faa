"""Every knob of the renderer (no bpy). The ones that may differ per hair object are also an
ObjectLook's (object_look.py); the Blender settings map onto both in blender/settings_map.py."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

from ..gpu.gl_context import parse_tier
from ..strands import DEFAULT_HAIR_COLOR, DEFAULT_STRAND_DIAMETER, HairError
from . import techniques
from .shader_interface import DEFERRED_NODE_WORDS, FAR_DEPTH, NODE_WORDS
from .shader_interface import MAX_LIGHTS  # noqa: F401 (the frame's light cap)
from .lod import LODS
from .thinning import COMPENSATIONS

LENGTH_FIELDS = ("default_thickness", "strand_spacing", "shadow_epsilon", "mesh_shadow_bias")   # in metres
MAX_SORTED_FRAGMENTS = 32
NODE_BYTES = 4 * NODE_WORDS    # one shaded fragment-list node: rgb half/half/half, alpha u8, shadow u8, depth, next
DEFERRED_NODE_BYTES = 4 * DEFERRED_NODE_WORDS  # one deferred node: depth, next, tangent + object, colour, offsets
MAX_SHORTCUT_LAYERS = 8  # ShortCut composites at most this many nearest layers in order (4 bytes a pixel each)



class SettingsError(HairError):
    """A Settings knob out of range (the CLI prints it as one line)."""


def check_thinning(knobs, owner: str) -> None:
    """The thinned tier's per-object knobs (Settings' and ObjectLook's alike), made floats."""
    for name in ("lod_strands_per_px", "lod_min_share"):
        value = float(getattr(knobs, name))
        if not np.isfinite(value) or value < 0.0 or (name == "lod_min_share" and value > 1.0):
            raise SettingsError(f"{owner}.{name} must be finite and >= 0{' and <= 1' if name == 'lod_min_share' else ''}, "
                                f"got {value}")
        object.__setattr__(knobs, name, value)


def colour(value, name: str) -> tuple:
    """Three finite floats (linear RGB), or a SettingsError naming the knob."""
    try:
        rgb = np.asarray(value, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise SettingsError(f"{name} must be three numbers (linear RGB), got {value!r}") from None
    if not np.isfinite(rgb).all():
        raise SettingsError(f"{name} must be finite, got {tuple(rgb)}")
    return tuple(float(c) for c in rgb)


@dataclass
class Settings:
    # --- shading: Kajiya-Kay with TressFX dual shifted highlights -------------------------
    diffuse: float = 0.75                  # diffuse weight of sin(T, L)
    primary_shift: float = 0.08            # primary highlight tangent shift toward the tip
    primary_exponent: float = 120.0
    primary_strength: float = 0.30         # primary highlight in the light's colour
    primary_tint: tuple = (1.0, 1.0, 1.0)  # times the light's colour in the primary highlight
    secondary_shift: float = 0.10          # secondary highlight tangent shift toward the root
    secondary_exponent: float = 24.0
    secondary_strength: float = 0.40       # secondary highlight in the hair colour
    secondary_tint: tuple = (1.0, 1.0, 1.0)  # times the hair colour in the secondary highlight
    ambient: tuple = (0.06, 0.06, 0.07)    # ambient light (times the hair colour)
    default_color: tuple = DEFAULT_HAIR_COLOR  # hair colour where the StrandSet has none
    default_thickness: float = DEFAULT_STRAND_DIAMETER  # strand diameter (m) where the StrandSet has none

    # --- approximated deep shadow maps ---------------------------------------------------
    shadows: bool = True
    shadow_map_size: int = 1024            # texels per side, one tile per light
    strand_spacing: float = 2e-3           # assumed distance between strands along a light ray (m)
    shadow_opacity: float = 0.2            # opacity of one strand for the light
    shadow_epsilon: float = 5e-4           # depth past the first strand that counts as behind it (m)
    pcf_radius: int = 2                    # Gaussian PCF kernel (2r+1)^2
    pcf_stride: float = 1.0                # texels between PCF taps

    # --- the scene's meshes beside the hair (meshes.py; headless frames draw them) ---------
    meshes_cast_shadows: bool = True       # meshes shadow the hair (an opaque depth map per shadowed light)
    hair_shadow_on_meshes: bool = True     # the hair's deep shadow darkens the meshes under it
    mesh_shadow_bias: float = 2e-3         # light depth a hair point must lie past a mesh to be in its shadow (m)
    meshes_in_image: bool = True           # False: a host draws them (the viewport's offscreen path): the image
                                           # holds the hair alone, AOVs mesh_shadow and mesh_depth the rest

    # --- order-independent transparency (techniques/: linked lists, ShortCut, opaque) and coverage AA
    oit_technique: str = "lists"           # a registered technique: "lists" | "shortcut" (bounded memory) | "opaque" (forced)
    shortcut_layers: int = 4               # ShortCut: K nearest layers per pixel composited in order
    opaque: Optional[bool] = None          # None: opaque when every point's transparency ~ 0
    opaque_threshold: float = 1e-3         # transparency below this counts as opaque
    coverage_aa: bool = True
    node_budget_bytes: int = 128 << 20     # fragment-list node pool (16 B per node)
    sorted_fragments: int = 8              # K nearest fragments kept sorted per pixel
    deferred_shading: bool = True          # lists: the resolve shades the K nearest (PCF), the rest one tap
    min_width_px: float = 1.0              # strands are drawn at least this wide
    aa_pad_px: float = 0.5                 # quad extends this far past the edge for coverage AA (alpha is 0 beyond 0.5)

    # --- frame graph ----------------------------------------------------------------------
    force_tier: Optional[str] = None       # "3.3" runs the 3.3 path on a 4.3 context
    ambient_occlusion: bool = False        # local AO from a strand density grid (passes/ambient_occlusion.py)
    ao_resolution: int = 64                # AO density grid voxels per side (32..512)
    ao_strength: float = 0.5               # AO = exp(-strength * strand layers per voxel around the point)
    ao_radius_voxels: float = 1.5          # AO tap distance from the point, in voxels
    background_depth: float = FAR_DEPTH    # depth where no hair is (finite, like Blender's Z)
    timing: bool = True                    # GPU timer queries, one per pass run
    keep_outputs: bool = True              # passes may keep last frame's shadow maps and grids (False: redrawn)

    # --- level of detail (see lod.py) -----------------------------------------------------
    lod: str = "raster"                    # "raster" (every strand) | "thinned" | "volume" | "auto" (per object by screen size)
    lod_raster_px: float = 40.0            # projected diameter at or above which strands are drawn (report --calibrate)
    lod_volume_px: float = 20.0            # at or below which the volume is raymarched (report --calibrate)
    lod_hysteresis: float = 0.1            # fraction a size must pass a threshold by to switch back
    lod_strands_per_px: float = 16.0       # thinned tier: strands kept across each pixel (thinning.py; 0: every strand; report --calibrate)
    lod_min_share: float = 0.001           # the thinned tier draws at least this share of the strands
    lod_max_layers: float = 8.0            # coverage layers the thinned strands keep (thinning.py; 0: all)
    lod_share_band: float = 0.5            # strands within this fraction of the cut fade in and out (no popping)
    lod_compensation: str = "width"        # how a share keeps the groom's density: "width" | "opacity" | "both"
    lod_share_scale: float = 1.0           # times every object's share (the overlay's navigation budget)
    lod_full_strands: bool = False         # auto draws every strand where it draws strands (the overlay's last refinement)
    volume_resolution: int = 0             # voxel grid per side (32..512); 0: from screen size
    volume_method: str = "segment"         # "segment" (3-D DDA) | "vertex"
    volume_strand_stride: int = 0          # voxelize every k-th strand (weight k); 0: from strands per voxel
    volume_step_voxels: float = 0.5        # view ray step of the raymarch
    volume_density_threshold: float = 0.5  # isosurface level (strand counts per voxel, filtered)
    volume_shadow_step_voxels: float = 1.0 # light march step (at most one strand spacing, see raymarch)
    volume_empty_space_skipping: bool = True  # min/max mip hierarchy (GPU grids)
    hold_volume_grids: bool = False        # keep each object's last grid size and stride (navigation)

    def __post_init__(self):
        for name in ("diffuse", "primary_shift", "primary_exponent", "primary_strength",
                     "secondary_shift", "secondary_exponent", "secondary_strength",
                     "default_thickness", "strand_spacing", "shadow_opacity", "shadow_epsilon",
                     "pcf_stride", "min_width_px", "aa_pad_px", "background_depth", "opaque_threshold",
                     "mesh_shadow_bias",
                     "volume_step_voxels", "volume_density_threshold", "volume_shadow_step_voxels"):
            value = float(getattr(self, name))
            if not np.isfinite(value):
                raise SettingsError(f"Settings.{name} must be finite, got {value}")
            setattr(self, name, value)
        for name in ("primary_exponent", "secondary_exponent", "default_thickness", "shadow_epsilon",
                     "pcf_stride", "min_width_px", "aa_pad_px", "mesh_shadow_bias"):
            if getattr(self, name) < 0.0:
                raise SettingsError(f"Settings.{name} must be >= 0, got {getattr(self, name)}")
        if self.strand_spacing <= 0.0:
            raise SettingsError("Settings.strand_spacing must be > 0")
        self.shadow_opacity = min(max(self.shadow_opacity, 0.0), 1.0)
        for name in ("ambient", "default_color", "primary_tint", "secondary_tint"):
            setattr(self, name, colour(getattr(self, name), f"Settings.{name}"))
        self.shadow_map_size = int(min(max(int(self.shadow_map_size), 16), 4096))
        self.pcf_radius = int(min(max(int(self.pcf_radius), 0), 4))
        self.sorted_fragments = int(self.sorted_fragments)
        if not 1 <= self.sorted_fragments <= MAX_SORTED_FRAGMENTS:
            raise SettingsError(f"Settings.sorted_fragments must be 1..{MAX_SORTED_FRAGMENTS}")
        self.node_budget_bytes = max(int(self.node_budget_bytes), 0)
        if self.oit_technique not in techniques.REGISTRY:
            raise SettingsError(f"Settings.oit_technique must be {techniques.choices_text()}, "
                                f"not {self.oit_technique!r}")
        self.shortcut_layers = int(self.shortcut_layers)
        if not 1 <= self.shortcut_layers <= MAX_SHORTCUT_LAYERS:
            raise SettingsError(f"Settings.shortcut_layers must be 1..{MAX_SHORTCUT_LAYERS}, "
                                f"got {self.shortcut_layers}")
        try:
            parse_tier(self.force_tier)
        except ValueError as exc:
            raise SettingsError(f"Settings.force_tier: {exc}") from None
        self.ao_resolution = int(self.ao_resolution)
        if not 32 <= self.ao_resolution <= 512:
            raise SettingsError(f"Settings.ao_resolution must be 32..512, got {self.ao_resolution}")
        for name in ("ao_strength", "ao_radius_voxels"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0.0:
                raise SettingsError(f"Settings.{name} must be finite and >= 0, got {value}")
            setattr(self, name, value)
        self._check_lod()
        self.volume_resolution = int(self.volume_resolution)
        if self.volume_resolution and not 32 <= self.volume_resolution <= 512:
            raise SettingsError(f"Settings.volume_resolution must be 0 (auto) or 32..512, not {self.volume_resolution}")
        self.volume_strand_stride = int(self.volume_strand_stride)
        if not 0 <= self.volume_strand_stride <= 64:
            raise SettingsError(f"Settings.volume_strand_stride must be 0 (auto) or 1..64, not {self.volume_strand_stride}")
        if self.volume_step_voxels <= 0.0 or self.volume_shadow_step_voxels <= 0.0:
            raise SettingsError("Settings.volume_step_voxels and volume_shadow_step_voxels must be > 0")
        self.volume_step_voxels = max(self.volume_step_voxels, 0.05)
        if self.volume_method not in ("segment", "vertex"):
            raise SettingsError(f"Settings.volume_method must be segment or vertex, not {self.volume_method!r}")

    def _check_lod(self) -> None:
        if self.lod not in LODS:
            raise SettingsError(f"Settings.lod must be raster, thinned, volume or auto, not {self.lod!r}")
        check_thinning(self, "Settings")
        if self.lod_compensation not in COMPENSATIONS:
            raise SettingsError(f"Settings.lod_compensation must be {', '.join(COMPENSATIONS)}, "
                                f"not {self.lod_compensation!r}")
        if not (np.isfinite(float(self.lod_max_layers)) and float(self.lod_max_layers) >= 0.0):
            raise SettingsError(f"Settings.lod_max_layers must be finite and >= 0, got {self.lod_max_layers}")
        self.lod_max_layers = float(self.lod_max_layers)
        for name in ("lod_share_band", "lod_share_scale"):
            value = float(getattr(self, name))
            if not (np.isfinite(value) and 0.0 <= value <= 1.0):
                raise SettingsError(f"Settings.{name} must be within 0..1, got {value}")
            setattr(self, name, value)
        if not 0.0 <= float(self.lod_volume_px) < float(self.lod_raster_px):
            raise SettingsError("Settings.lod_volume_px must be >= 0 and below lod_raster_px")
        self.lod_hysteresis = min(max(float(self.lod_hysteresis), 0.0), 0.5)

    def replace(self, **changes) -> "Settings":
        return replace(self, **changes)

    def in_scene_units(self, units_per_metre: float) -> "Settings":
        """These settings for a scene measured in other units (TressFX assets: centimetres,
        100 per metre): the lengths in LENGTH_FIELDS scaled, everything else kept, so the
        frame looks as the same hair in metres would."""
        scale = float(units_per_metre)
        if not (np.isfinite(scale) and scale > 0.0):
            raise SettingsError(f"units per metre must be finite and > 0, got {units_per_metre}")
        return self.replace(**{name: getattr(self, name) * scale for name in LENGTH_FIELDS})

    @property
    def node_capacity(self) -> int:
        """Nodes the budget holds when every fragment is shaded at build (the larger deferred
        node holds fewer: DEFERRED_NODE_BYTES)."""
        return self.node_budget_bytes // NODE_BYTES
