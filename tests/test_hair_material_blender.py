"""A hair object's material read in bpy (blender/hair_material.py) onto its look
(settings_map.object_look): every parametrization and the Huang model read back by the node
input names and identifiers of this Blender, which material and which node count, the panel's
Own override, colour attributes still winning, and the check the issue asks for: Blender's
melanin presets for black, brown, red and blond hair rendered by Cycles and by the preview agree
in the order of their brightness and redness and in their mean colour within a stated factor."""
import math

import bpy
import numpy as np
import pytest

from hair_preview.addon.blender import hair_export, hair_io, settings_map
from hair_preview.addon.blender.hair_material import hair_material, hair_materials
from hair_preview.addon.blender.scene_view import camera_view, scene_lights
from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.jobs.frame_files import read_exr
from hair_preview.addon.render import HairObject, ObjectLook, View, render_frame
from hair_preview.addon.render.hair_material import HAIR_FIELDS, HairMaterial, preview_look
from hair_preview.addon.strands import StrandSet
from test_render_frame import sphere_hair

pytestmark = pytest.mark.usefixtures("addon")

LUMA = np.array([0.2126, 0.7152, 0.0722])   # Rec. 709 linear luminance
INPUTS = {          # node input (by its name in the UI) -> HairMaterial field, and a distinct value
    "Color": ("color", (0.3, 0.2, 0.1)), "Melanin": ("melanin", 0.6), "Melanin Redness": ("melanin_redness", 0.4),
    "Tint": ("tint", (0.9, 0.8, 0.7)), "Absorption Coefficient": ("absorption", (0.5, 0.6, 0.7)),
    "Roughness": ("roughness", 0.25), "Radial Roughness": ("radial_roughness", 0.45), "Coat": ("coat", 0.2),
    "IOR": ("ior", 1.6), "Offset": ("offset", math.radians(3.0)), "Random Color": ("random_color", 0.1),
    "Random Roughness": ("random_roughness", 0.15),
}
HUANG_INPUTS = {"Aspect Ratio": ("aspect_ratio", 0.7), "Reflection": ("reflection", 0.3),
                "Transmission": ("transmission", 0.6), "Secondary Reflection": ("secondary_reflection", 0.9)}


@pytest.fixture
def scene(empty_scene):
    return empty_scene


def hair_object(name="Hair", colour=False):
    hair = sphere_hair(300, seed=43)
    strands = StrandSet(points=hair.points, offsets=hair.offsets, thickness=hair.thickness,
                        color=hair.color if colour else None)
    return hair_io.add_curves_object(strands, name)


def node_tree(material):
    """The material's node tree (a new 4.x material has none until asked for)."""
    if material.node_tree is None:
        material.use_nodes = True
    return material.node_tree


def hair_bsdf_material(name, parametrization="MELANIN", **by_name):
    """A material whose output's Surface is a Principled Hair BSDF; inputs set by their UI names."""
    material = bpy.data.materials.new(name)
    tree = node_tree(material)
    tree.nodes.clear()
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    bsdf = tree.nodes.new("ShaderNodeBsdfHairPrincipled")
    tree.links.new(bsdf.outputs["BSDF"], output.inputs["Surface"])
    bsdf.parametrization = parametrization
    for label, value in by_name.items():
        socket = next(s for s in bsdf.inputs if s.name == label)
        socket.default_value = (*value, 1.0) if socket.type == "RGBA" else value
    return material, bsdf


def hair_fields(values) -> np.ndarray:
    """The look fields a hair BSDF sets, flat (``values``: an ObjectLook or preview_look's dict)."""
    get = values.get if isinstance(values, dict) else (lambda name: getattr(values, name))
    return np.concatenate([np.atleast_1d(np.asarray(get(name), dtype=np.float64)) for name in HAIR_FIELDS])


def assert_reads(got: HairMaterial, expected: HairMaterial):
    for name, want in vars(expected).items():
        have = getattr(got, name)
        if isinstance(want, str):
            assert have == want, name
        else:
            assert have == pytest.approx(want, rel=1e-6), name


# ---- reading the node ------------------------------------------------------------------------

@pytest.mark.parametrize("parametrization", ["ABSORPTION", "MELANIN", "COLOR"])
def test_each_parametrization_reads_back(scene, parametrization):
    obj = hair_object()
    material, _bsdf = hair_bsdf_material("Fur", parametrization, **{k: v for k, (_, v) in INPUTS.items()})
    obj.data.materials.append(material)
    expected = HairMaterial(parametrization=parametrization, name="Fur", **dict(INPUTS.values()))
    assert_reads(hair_material(obj), expected)
    look, mapped = settings_map.object_look(obj), preview_look(expected)
    assert np.allclose(hair_fields(look), hair_fields(mapped), rtol=1e-5, atol=1e-9)
    obj.hair_preview.color_source = "OWN"
    own = settings_map.object_look(obj)
    assert {f: v for f, v in vars(look).items() if f not in mapped} == \
        {f: v for f, v in vars(own).items() if f not in mapped}, "the rest: the panel's own"
    assert np.allclose(hair_fields(own), hair_fields(ObjectLook()))


def test_the_huang_model_reads_its_lobes(scene):
    obj = hair_object()
    material, bsdf = hair_bsdf_material("Fur", **{k: v for k, (_, v) in {**INPUTS, **HUANG_INPUTS}.items()})
    if not hasattr(bsdf, "model"):
        pytest.skip(f"Blender {bpy.app.version_string} has no Huang model (4.0+)")
    bsdf.model = "HUANG"
    obj.data.materials.append(material)
    expected = HairMaterial(model="HUANG", parametrization="MELANIN", name="Fur",
                            **dict(INPUTS.values()), **dict(HUANG_INPUTS.values()))
    assert_reads(hair_material(obj), expected)
    assert {s.identifier for s in bsdf.inputs} >= {"R lobe", "TT lobe", "TRT lobe"}, \
        "the lobes' identifiers differ from their names: both are read"


def test_which_material_and_which_node(scene):
    obj = hair_object()
    assert hair_material(obj) is None, "no material: the panel's colours"
    plain = bpy.data.materials.new("Display")
    plain.diffuse_color = (0.6, 0.3, 0.1, 1.0)
    obj.data.materials.append(plain)
    read = hair_material(obj)
    assert (read.model, read.name) == ("PLAIN", "Display")
    assert read.color == pytest.approx((0.6, 0.3, 0.1)), "4.x: no nodes; 5.x: a factory Principled BSDF"
    surface = bpy.data.materials.new("Surface")
    next(n for n in node_tree(surface).nodes if n.bl_idname == "ShaderNodeBsdfPrincipled").inputs[
        "Base Color"].default_value = (0.1, 0.5, 0.2, 1.0)
    obj.data.materials[0] = surface
    assert hair_material(obj).color == pytest.approx((0.1, 0.5, 0.2)) and hair_material(obj).model == "PLAIN"

    fur, bsdf = hair_bsdf_material("Fur", Melanin=0.3)
    tree = fur.node_tree
    mix = tree.nodes.new("ShaderNodeMixShader")
    tree.links.new(bsdf.outputs["BSDF"], mix.inputs[2])
    tree.links.new(mix.outputs[0], tree.get_output_node("CYCLES").inputs["Surface"])
    obj.data.materials.append(fur)
    assert hair_material(obj).melanin == pytest.approx(0.3), "a later slot's hair BSDF, behind a Mix Shader"
    mix.mute = True
    assert hair_material(obj).melanin == pytest.approx(0.3), "a muted mix passes its shaders on"
    bsdf.mute = True
    assert hair_material(obj).model == "PLAIN", "a muted hair BSDF colours nothing: the first slot's colour"


def test_particle_hair_takes_the_material_its_system_names(scene):
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.1)
    head = bpy.context.active_object
    head.modifiers.new("Hair", "PARTICLE_SYSTEM").particle_system.settings.type = "HAIR"
    skin = bpy.data.materials.new("Skin")
    fur, _bsdf = hair_bsdf_material("Fur", Melanin=0.7)
    head.data.materials.append(skin)
    head.data.materials.append(fur)
    head.particle_systems[0].settings.material = 2
    assert hair_materials(head) == [fur]
    assert hair_material(head).melanin == pytest.approx(0.7)
    head.particle_systems[0].settings.material = 1
    assert hair_materials(head) == [skin] and hair_material(head).model == "PLAIN"


# ---- onto the look ---------------------------------------------------------------------------

def test_own_colours_win_when_asked_and_where_the_material_sets_nothing(scene):
    obj = hair_object()
    p = obj.hair_preview
    p.base_color, p.primary_strength, p.secondary_tint = (0.5, 0.25, 0.125), 0.5, (0.5, 1.0, 1.0)
    own = settings_map.object_look(obj)
    assert own.base_color == pytest.approx((0.5, 0.25, 0.125)) and p.color_source == "MATERIAL"
    plain = bpy.data.materials.new("Display")
    plain.diffuse_color = (0.6, 0.3, 0.1, 1.0)
    obj.data.materials.append(plain)
    look = settings_map.object_look(obj)
    assert look.base_color == pytest.approx((0.6, 0.3, 0.1)), "a plain material: its colour"
    assert look.primary_strength == pytest.approx(0.5) and look.secondary_tint == (0.5, 1.0, 1.0), \
        "and the panel's highlights"
    fur, _bsdf = hair_bsdf_material("Fur", Melanin=0.5)
    obj.data.materials[0] = fur
    look = settings_map.object_look(obj)
    assert np.array_equal(hair_fields(look), hair_fields(preview_look(hair_material(obj))))
    p.color_source = "OWN"
    assert settings_map.object_look(obj) == own


def test_a_colour_attribute_still_wins_over_the_material(scene, gpu):
    """The shaders use the base colour only where the strands carry none: two materials of
    different colours draw a coloured groom the same, an uncoloured one differently."""
    view = View.look_at((0.0, -0.6, 0.0), (0.0, 0.0, -0.02), fov_y_deg=30.0, width=64, height=64)
    red, green = bpy.data.materials.new("Red"), bpy.data.materials.new("Green")
    red.diffuse_color, green.diffuse_color = (0.8, 0.1, 0.1, 1.0), (0.1, 0.8, 0.1, 1.0)
    frames = {}
    for coloured in (True, False):
        obj = hair_object(f"Hair{coloured}", colour=coloured)
        strands = hair_export.object_strands(obj, bpy.context.evaluated_depsgraph_get())
        for material in (red, green):
            obj.data.materials.clear()
            obj.data.materials.append(material)
            look = settings_map.object_look(obj)
            frames[coloured, material.name] = render_frame([HairObject("h", strands, look=look)], view,
                                                           ctx=gpu).color
        bpy.data.objects.remove(obj)
    assert frames[True, "Red"][..., 3].sum() > 50.0
    assert np.array_equal(frames[True, "Red"], frames[True, "Green"])
    assert not np.allclose(frames[False, "Red"], frames[False, "Green"])


# ---- the check: Cycles and the preview on the same groom -------------------------------------

# Blender's manual lists Melanin 0.25 blonde, 0.5 reddish, 0.75 brown and 1 black: pbrt's and
# d'Eon et al. 2011's eumelanin concentrations 0.3, 1.3 and 8 through Cycles' -ln(1 - melanin).
# Redness 0 keeps black, brown and blond eumelanin hair; red hair is pheomelanin (redness 1).
PRESETS = {"black": (1.0, 0.0), "brown": (0.75, 0.0), "red": (0.5, 1.0), "blond": (0.25, 0.0)}
SIZE = 96
# What the check measured (bpy 5.0.1, 2 cores; 5.3.1 and 4.2.13 within 0.02): Cycles / preview
# mean luminance 1.31 black, 1.22 brown, 0.86 red, 0.67 blond; the preview's red/green over
# Cycles' 1.00, 1.14, 1.37, 1.19. So: every luminance ratio within 2x, red/green within 1.5x.
LUMINANCE_FACTOR = 2.0
REDNESS_FACTOR = 1.5


def _cycles_scene(scene):
    """A 6000-strand groom in a Principled Hair BSDF (melanin), a camera, a sun, a black world
    (the preview's ambient term has no counterpart there: it is off on both sides)."""
    try:
        scene.render.engine = "CYCLES"
    except TypeError:
        pytest.skip("this bpy has no Cycles")
    groom = scalp_groom(6000, 12, "straight", 3, root_thickness=1.8e-3, tip_thickness=4.5e-4)
    hair = hair_io.add_curves_object(StrandSet(points=groom.points, offsets=groom.offsets,
                                               thickness=groom.thickness), "Hair")
    hair.hair_preview.lod = "RASTER"
    material, bsdf = hair_bsdf_material("Hair")
    hair.data.materials.append(material)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    camera.location, camera.rotation_euler = (0.0, -1.0, -0.06), (math.radians(90.0), 0.0, 0.0)
    scene.camera = camera
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    scene.collection.objects.link(sun)
    sun.data.energy = 3.0
    sun.rotation_euler = (math.radians(40.0), math.radians(20.0), math.radians(30.0))
    scene.world = bpy.data.worlds.new("Black")
    scene.world.color = (0.0, 0.0, 0.0)
    for node in scene.world.node_tree.nodes if scene.world.node_tree else ():   # 5.x: a grey Background
        if node.type == "BACKGROUND":
            node.inputs["Strength"].default_value = 0.0
    render = scene.render
    render.resolution_x = render.resolution_y = SIZE
    render.resolution_percentage, render.film_transparent = 100, True
    render.image_settings.file_format, render.image_settings.color_depth = "OPEN_EXR", "32"
    cycles = scene.cycles
    cycles.device, cycles.samples, cycles.seed = "CPU", 32, 0
    cycles.use_denoising = cycles.use_adaptive_sampling = False
    scene.cycles_curves.shape = "THICK"
    bpy.context.view_layer.update()
    return hair, bsdf


def _mean_colour(rgba: np.ndarray) -> tuple:
    """The hair's mean linear colour (premultiplied colour over coverage) and its coverage."""
    alpha = float(rgba[..., 3].sum())
    return rgba[..., :3].reshape(-1, 3).sum(axis=0) / max(alpha, 1e-9), alpha


def test_melanin_presets_agree_with_cycles(scene, gpu, tmp_path):
    hair, bsdf = _cycles_scene(scene)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    strands = hair_export.object_strands(hair, depsgraph)
    view = camera_view(scene, scene.camera, SIZE, SIZE, depsgraph)
    lights = scene_lights(scene, depsgraph, np.mean(strands.bbox(), axis=0))
    frame = settings_map.frame_settings(scene).replace(ambient=(0.0, 0.0, 0.0))
    cycles, preview = {}, {}
    for name, (melanin, redness) in PRESETS.items():
        bsdf.inputs["Melanin"].default_value, bsdf.inputs["Melanin Redness"].default_value = melanin, redness
        scene.render.filepath = str(tmp_path / f"{name}.exr")
        bpy.ops.render.render(write_still=True)
        channels = read_exr(scene.render.filepath)
        cycles[name] = _mean_colour(np.stack([channels[c] for c in "RGBA"], axis=-1))
        drawn = render_frame([HairObject("Hair", strands, look=settings_map.object_look(hair))], view, lights,
                             frame, ctx=gpu)
        preview[name] = _mean_colour(drawn.color)
    rows = {name: (cycles[name][0], preview[name][0]) for name in PRESETS}
    table = "\n".join(f"{n:6} cycles {np.round(c, 4)} preview {np.round(p, 4)} luminance ratio "
                      f"{(c @ LUMA) / (p @ LUMA):.2f} red/green {c[0] / c[1]:.2f} {p[0] / p[1]:.2f}"
                      for n, (c, p) in rows.items())
    print(table)
    for name in PRESETS:
        assert cycles[name][1] == pytest.approx(preview[name][1], rel=0.1), "both draw the same hair"

    def order(key, side):
        return sorted(PRESETS, key=lambda n: key(rows[n][side]))

    luminance, red_green = (lambda c: c @ LUMA), (lambda c: c[0] / c[1])
    assert order(luminance, 0) == order(luminance, 1) == ["black", "brown", "red", "blond"], table
    assert order(red_green, 0) == order(red_green, 1) == ["black", "brown", "blond", "red"], table
    for c, p in rows.values():
        assert 1.0 / LUMINANCE_FACTOR < (c @ LUMA) / (p @ LUMA) < LUMINANCE_FACTOR, table
        assert 1.0 / REDNESS_FACTOR < red_green(p) / red_green(c) < REDNESS_FACTOR, table
