"""The demo scene: a scalp sphere, the procedural groom as a Curves object,
a camera framing it and a sun light."""
from __future__ import annotations

import math

import bpy

from ..groom import scalp_groom
from ..strands import DEFAULT_HAIR_COLOR
from .hair_io import add_curves_object


def build_demo_scene(strands: int = 20000, points: int = 16, style: str = "wavy", seed: int = 1):
    """Empties the current file and builds the demo; returns the hair object. Only the
    factory startup file: resetting the preferences too would disable this extension."""
    bpy.ops.wm.read_homefile(use_factory_startup=True, use_empty=True)
    scene = bpy.context.scene
    groom = scalp_groom(strands, points, style, seed)
    hair = add_curves_object(groom, "Hair")
    material = bpy.data.materials.new("Hair")
    material.diffuse_color = (*DEFAULT_HAIR_COLOR, 1.0)
    hair.data.materials.append(material)

    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.098, segments=48, ring_count=24)
    scalp = bpy.context.active_object
    scalp.name = "Scalp"
    bpy.ops.object.shade_smooth()
    hair.data.surface = scalp

    cam_data = bpy.data.cameras.new("Camera")
    cam_data.lens = 50.0
    camera = bpy.data.objects.new("Camera", cam_data)
    scene.collection.objects.link(camera)
    camera.location = (0.0, -1.25, -0.08)
    camera.rotation_euler = (math.radians(90.0), 0.0, 0.0)
    scene.camera = camera

    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = 2.5
    sun = bpy.data.objects.new("Sun", sun_data)
    scene.collection.objects.link(sun)
    sun.rotation_euler = (math.radians(40.0), math.radians(20.0), math.radians(30.0))

    scene.render.resolution_x, scene.render.resolution_y = 1280, 720
    return hair
