"""What the solver needs from a Blender scene, read in one place: an object's SimParams from its
``hair_preview.simulation`` settings (the profiles blended, the overrides over them, wind,
collisions, the scene's units), the frames it runs over, and which meshes are colliders (their
fields and capsules: sim_colliders.py)."""
from __future__ import annotations

from dataclasses import replace

import bpy
import numpy as np

from ..sim.params import SimError, SimParams, blend
from ..strands import HairError

OVERRIDES = ("damping", "global_stiffness", "global_range", "local_stiffness", "local_iterations",
             "length_iterations", "substeps", "gravity", "friction")
PROFILE_WEIGHTS = {"dry": "weight_dry", "wet": "weight_wet", "stiff": "weight_stiff"}
GRAVITY_DIRECTION = (0.0, 0.0, -1.0)     # Blender is Z up


def simulation_settings(obj):
    """The object's simulation settings when it is a Curves object with its simulation on, else
    None (also while the add-on's settings classes are not registered)."""
    settings = getattr(getattr(obj, "hair_preview", None), "simulation", None)
    if obj.type != "CURVES" or settings is None or not settings.enabled:
        return None
    return settings


def sim_params(obj, scene, wind_direction) -> SimParams:
    """SimParams from the object's settings; ``wind_direction``: the wind object's at the start
    frame, or None for the settings' own vector."""
    s = obj.hair_preview.simulation
    try:
        base = blend({name: getattr(s, prop) for name, prop in PROFILE_WEIGHTS.items()})
    except SimError as exc:
        raise HairError(f"object {obj.name!r}: simulation: {exc} (Dry, Wet and Stiff weights)") from None
    overrides = {name: getattr(s, name) for name in OVERRIDES if getattr(s, "use_" + name)}
    direction = tuple(wind_direction) if wind_direction is not None else tuple(s.wind_direction)
    return replace(base, **overrides, gravity_direction=GRAVITY_DIRECTION, wind_direction=direction,
                   wind_strength=s.wind_strength, wind_turbulence=s.wind_turbulence, wind_seed=s.wind_seed,
                   collisions=s.collisions, units_per_metre=units_per_metre(scene))


def units_per_metre(scene) -> float:
    """Scene units in a metre (Blender's unit scale is metres per unit)."""
    scale = float(scene.unit_settings.scale_length)
    return 1.0 / scale if scale > 0.0 else 1.0


def start_frame(obj, scene) -> int:
    s = obj.hair_preview.simulation
    return int(s.start_frame) if s.use_start_frame else int(scene.frame_start)


def frames_per_second(scene) -> float:
    return float(scene.render.fps) / float(scene.render.fps_base)


def wind_axis(obj, depsgraph):
    """The wind object's world Z axis (unit), or None without one."""
    wind = obj.hair_preview.simulation.wind_object
    if wind is None:
        return None
    z = np.array(wind.evaluated_get(depsgraph).matrix_world, np.float64)[:3, 2]
    length = float(np.linalg.norm(z))
    return tuple((z / length).tolist()) if length > 1e-12 else None


def collider_objects(scene) -> list:
    """The scene's meshes flagged as hair colliders (hidden ones too: collision proxies often
    are), by name."""
    return sorted((o for o in scene.objects if o.type == "MESH" and getattr(o, "hair_preview", None) is not None
                   and o.hair_preview.collider), key=lambda o: o.name_full)


def cache_folder(obj, required: bool = True):
    """The object's bake folder as an absolute path; a folder relative to an unsaved .blend is
    an error when ``required`` (a bake), else None (nothing can be baked there yet)."""
    raw = obj.hair_preview.simulation.cache_folder or f"//hair_sim/{bpy.path.clean_name(obj.name)}/"
    if raw.startswith("//") and not bpy.data.filepath and obj.library is None:
        if required:
            raise HairError(f"object {obj.name!r}: the cache folder {raw} is relative to the .blend, which is "
                            f"not saved yet: save it or give an absolute cache folder")
        return None
    return bpy.path.abspath(raw, library=obj.library)
