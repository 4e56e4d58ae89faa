"""The demo scene: a head (the scalp sphere the groom grows on, and a neck) in a skin
material, the procedural groom as a Curves object with its face left open, a camera framing
it, a key sun and a shadowless fill."""
from __future__ import annotations

import math

import bpy

from ..groom import scalp_groom
from ..strands import DEFAULT_HAIR_COLOR
from . import compat
from .hair_io import add_curves_object


def build_demo_scene(strands: int = 20000, points: int = 16, style: str = "wavy", seed: int = 1):
    """Empties the current file and builds the demo; returns the hair object. Only the
    factory startup file: resetting the preferences too would disable this extension."""
    bpy.ops.wm.read_homefile(use_factory_startup=True, use_empty=True)
    scene = bpy.context.scene
    groom = scalp_groom(strands, points, style, seed, face=True)
    hair = add_curves_object(groom, "Hair")
    material = bpy.data.materials.new("Hair")
    material.diffuse_color = (*DEFAULT_HAIR_COLOR, 1.0)
    hair.data.materials.append(material)

    skin = _skin_material()
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.098, segments=48, ring_count=24)
    scalp = bpy.context.active_object
    scalp.name = "Scalp"
    bpy.ops.object.shade_smooth()
    scalp.data.materials.append(skin)
    hair.data.surface = scalp
    bpy.ops.mesh.primitive_cylinder_add(radius=0.045, depth=0.16, location=(0.0, 0.0, -0.14), vertices=32)
    neck = bpy.context.active_object
    neck.name = "Neck"
    bpy.ops.object.shade_smooth()
    neck.data.materials.append(skin)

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
    fill_data = bpy.data.lights.new("Fill", "SUN")    # a soft fill from the front left, no shadow
    fill_data.energy = 0.6
    fill_data.use_shadow = False
    fill = bpy.data.objects.new("Fill", fill_data)
    scene.collection.objects.link(fill)
    fill.rotation_euler = (math.radians(70.0), 0.0, math.radians(-50.0))

    scene.render.resolution_x, scene.render.resolution_y = 1280, 720
    return hair


SKIN_COLOR = (0.62, 0.40, 0.30)   # linear RGB, a light skin tone


def _skin_material():
    """The head's material: a Principled BSDF in a skin tone (the headless frames read its Base
    Color; EEVEE and Cycles render it as it is)."""
    material = bpy.data.materials.new("Skin")
    material.diffuse_color = (*SKIN_COLOR, 1.0)
    principled = next(n for n in compat.node_tree_of(material).nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    principled.inputs["Base Color"].default_value = (*SKIN_COLOR, 1.0)
    return material
