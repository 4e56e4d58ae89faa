"""A Blender scene's camera and lights as the renderer's View and Lights."""
from __future__ import annotations

import math

import numpy as np

from ..render.lights import Light
from ..render.view import View
from ..strands import HairError


def camera_view(scene, camera, width: int, height: int, depsgraph) -> View:
    if camera is None or camera.type != "CAMERA":
        raise HairError("the scene has no camera (use --camera NAME or add one)")
    cam = camera.evaluated_get(depsgraph)
    render = scene.render
    projection = cam.calc_matrix_camera(depsgraph, x=width, y=height,
                                        scale_x=render.pixel_aspect_x, scale_y=render.pixel_aspect_y)
    return View(np.array(cam.matrix_world.inverted()), np.array(projection), width, height)


def scene_lights(scene, depsgraph, hair_center) -> list:
    """Visible lights. Suns keep their strength (irradiance, W/m²); point and
    spot power P (W) becomes the irradiance it gives at the hair's centre,
    P / (4π d²), because the preview shades without falloff. A light with its
    shadow off (``use_shadow``) casts none here either."""
    lights = []
    for obj in scene.objects:
        if obj.type != "LIGHT" or obj.hide_render:
            continue
        ev = obj.evaluated_get(depsgraph)
        data, m = ev.data, np.array(ev.matrix_world)
        direction = -m[:3, 2]
        position = m[:3, 3]
        color = tuple(data.color)
        shadow = {"cast_shadow": bool(getattr(data, "use_shadow", True))}
        if data.type == "SUN":
            lights.append(Light.sun(direction, color, data.energy, **shadow))
            continue
        d2 = max(float(np.sum((np.asarray(hair_center) - position) ** 2)), 1e-6)
        irradiance = data.energy / (4.0 * math.pi * d2)
        if data.type == "SPOT":
            lights.append(Light.spot(position, direction, data.spot_size, color, irradiance,
                                     spot_blend=data.spot_blend, **shadow))
        elif data.type == "POINT":
            lights.append(Light.point(position, color, irradiance, **shadow))
        else:  # AREA: a spot-like emitter facing -Z
            lights.append(Light.spot(position, direction, math.radians(160.0), color, irradiance, **shadow))
    return lights
