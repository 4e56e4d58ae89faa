"""Hair Preview settings stored in the .blend: ``scene.hair_preview`` (the frame),
``object.hair_preview`` (each hair object; a mesh's collider flag) and
``object.hair_preview.simulation`` (a Curves object's strand simulation). Defaults are the
renderer's and the solver's own (Settings, ObjectLook, the dry profile), so a new scene
previews as a headless render with no settings does; settings_map.py and sim_scene.py turn
them into what the renderer and the solver take.

No ``update=`` callbacks: an edit of an add-on property already redraws every window
(rna_property_update sends NC_WINDOW for ID-property-backed properties), and in the bpy
4.2.13 module any Python update callback makes the process segfault at exit (bpy_class_free
after Python is gone, from SpaceType's static destructor), so ``render`` would exit 139."""
import contextlib

import bpy

from ..render.object_look import ObjectLook
from ..render import techniques
from ..render.settings import MAX_SHORTCUT_LAYERS, Settings
from ..sim.params import MAX_ITERATIONS, MAX_SUBSTEPS, PROFILES

LOOK = ObjectLook()
FRAME = Settings()
DRY = PROFILES["dry"]
SHADOW_MAP_SIZES = (256, 512, 1024, 2048, 4096)
VOLUME_RESOLUTIONS = (0, 32, 64, 128, 256, 512)


def _float(name, default, description, **limits):
    return bpy.props.FloatProperty(name=name, default=default, description=description, **limits)


def _colour(name, default, description):
    return bpy.props.FloatVectorProperty(name=name, subtype="COLOR", size=3, min=0.0, soft_max=1.0,
                                         default=default, description=description)


def _bool(name, default, description):
    return bpy.props.BoolProperty(name=name, default=default, description=description)


def _enum(name, items, default, description):
    return bpy.props.EnumProperty(name=name, items=items, default=default, description=description)


def _int(name, default, description, **limits):
    return bpy.props.IntProperty(name=name, default=default, description=description, **limits)


def _override(name):
    return _bool(f"Override {name}", False, f"Use the value here instead of the profiles' blend for {name.lower()}")


class HairPreviewSceneSettings(bpy.types.PropertyGroup):
    enabled: _bool("Hair Preview", True, "Draw the Hair Preview overlay in the 3D views (the render "
                   "command draws either way)")
    quality: _enum("Quality", (
        ("DRAFT", "Draft", "Opaque strands without coverage anti-aliasing, half-size shadow maps, "
                           "a narrow shadow filter: the fastest"),
        ("BALANCED", "Balanced", "Per-pixel linked lists with coverage anti-aliasing, the objects' "
                                 "shadow map sizes: the renderer's defaults"),
        ("FINAL", "Final", "Twice the sorted fragments per pixel and the fragment memory, double-size "
                           "shadow maps, a wider shadow filter: the slowest")),
        "BALANCED", "Speed against quality for the whole frame")
    # the registered OIT techniques that have a scene identifier (techniques/, blender_id: stored in
    # .blend files by that identifier, so never renamed)
    oit_technique: _enum("Transparency Technique", techniques.blender_items(),
        techniques.get(FRAME.oit_technique).blender_id, "How transparent frames (and coverage anti-aliasing) blend the strands; objects set to "
                 "Opaque are drawn opaque either way")
    shortcut_layers: bpy.props.IntProperty(
        name="ShortCut Layers", default=FRAME.shortcut_layers, min=1, max=MAX_SHORTCUT_LAYERS,
        description="ShortCut: nearest fragments per pixel composited in order (the rest are averaged); "
                    "4 bytes a pixel each")
    navigation_mode: _bool("Navigation Mode", True, "While the view moves, draw opaque strands without "
                           "coverage anti-aliasing, a share of them sized to the navigation budget, and keep "
                           "the shadow maps and volume grids as they are")
    navigation_budget_ms: _float("Navigation Budget", 33.3, "Navigation Mode: the redraw time the share of "
                                 "strands drawn while the view moves aims at (measured per drawn segment)",
                                 min=1.0, soft_max=500.0)
    show_stats: _bool("Statistics", False, "Show the last frame's passes, timings and uploads in the "
                      "Hair Preview panel")
    # the scene's meshes beside the hair (headless frames draw them; the viewport when asked)
    meshes_cast_shadows: _bool("Meshes Shadow the Hair", FRAME.meshes_cast_shadows,
                               "The scene's meshes cast shadows onto the hair (an opaque depth map per "
                               "shadowed light): a head darkens the hair on its far side")
    hair_shadow_on_meshes: _bool("Hair Shadows Meshes", FRAME.hair_shadow_on_meshes,
                                 "The hair's deep shadow darkens the meshes under it (the scalp under "
                                 "dense hair)")
    viewport_meshes: _bool("Meshes in the Viewport", False,
                           "The overlay reads the scene's meshes too, so the two shadow settings above "
                           "apply in the viewport (Blender still draws the meshes; off: only headless "
                           "frames have these shadows)")


class HairPreviewSimulationSettings(bpy.types.PropertyGroup):
    """A Curves object's strand simulation (addon/sim): every curve is a simulated guide."""
    enabled: _bool("Simulation", False, "Simulate the strands on the timeline: the overlay, headless renders "
                   "and exports show the simulated (or baked) frame")
    solver: _enum("Solver", (
        ("AUTO", "Automatic", "The GPU kernels where the GPU has compute shaders (OpenGL 4.3), else the numpy "
                              "reference; the numpy reference after any GPU error"),
        ("CPU", "CPU (numpy)", "Always the numpy reference: the same result on every machine")),
        "AUTO", "What steps the simulation")

    # the TressFX profiles, blended by weight (sim.params.blend)
    weight_dry: _float("Dry", 1.0, "Weight of the dry profile: light damping, moderate stiffness", min=0.0,
                       soft_max=1.0)
    weight_wet: _float("Wet", 0.0, "Weight of the wet profile: heavier, damped, limp strands", min=0.0,
                       soft_max=1.0)
    weight_stiff: _float("Stiff", 0.0, "Weight of the stiff profile: strands that keep their groomed shape",
                         min=0.0, soft_max=1.0)

    # overrides of the blend, each used only when its switch is on
    use_damping: _override("Damping")
    damping: _float("Damping", DRY.damping, "Share of the velocity lost per 1/60 s (the same at every frame rate and substep count)", min=0.0, max=1.0)
    use_global_stiffness: _override("Global Stiffness")
    global_stiffness: _float("Global Stiffness", DRY.global_stiffness, "Pull toward the rest pose carried by "
                             "the head", min=0.0, max=1.0)
    use_global_range: _override("Global Range")
    global_range: _float("Global Range", DRY.global_range, "Share of each strand, from the root, that the "
                         "global pull reaches", min=0.0, max=1.0, subtype="FACTOR")
    use_local_stiffness: _override("Local Stiffness")
    local_stiffness: _float("Local Stiffness", DRY.local_stiffness, "Pull of each segment toward its rest "
                            "bend (keeps curls)", min=0.0, max=1.0)
    use_local_iterations: _override("Local Iterations")
    local_iterations: _int("Local Iterations", DRY.local_iterations, "Passes of the local shape constraints "
                           "per substep", min=0, max=MAX_ITERATIONS)
    use_length_iterations: _override("Length Iterations")
    length_iterations: _int("Length Iterations", DRY.length_iterations, "Passes of the length constraints "
                            "per substep", min=0, max=MAX_ITERATIONS)
    use_substeps: _override("Substeps")
    substeps: _int("Substeps", DRY.substeps, "Solver steps per frame", min=1, max=MAX_SUBSTEPS)
    use_gravity: _override("Gravity")
    gravity: _float("Gravity", DRY.gravity, "Gravity along the scene's -Z, in m/s\u00b2", min=0.0,
                    soft_max=30.0)

    # wind
    wind_object: bpy.props.PointerProperty(
        name="Wind Object", type=bpy.types.Object,
        description="Object whose Z axis (at the start frame) gives the wind's direction, as Blender's wind "
                    "force field blows; empty takes the direction below")
    wind_direction: bpy.props.FloatVectorProperty(
        name="Wind Direction", size=3, subtype="DIRECTION", default=DRY.wind_direction,
        description="Direction the wind blows toward, in world space, when there is no wind object")
    wind_strength: _float("Wind Strength", DRY.wind_strength, "Acceleration of a strand across the wind, in "
                          "m/s\u00b2 (0: no wind)", min=0.0, soft_max=50.0)
    wind_turbulence: _float("Turbulence", DRY.wind_turbulence, "Share of the wind that varies per strand and "
                            "step", min=0.0, max=1.0, subtype="FACTOR")
    wind_seed: _int("Wind Seed", DRY.wind_seed, "Seed of the turbulence (the same seed replays the same gusts)",
                    min=0)

    collisions: _bool("Collisions", DRY.collisions, "Push the strands out of the scene's collider meshes "
                      "(Object > Hair Preview > Hair Collider)")
    use_friction: _override("Friction")
    friction: _float("Friction", DRY.friction, "How strongly colliders hold the hair sliding on them: the "
                     "slide removed per unit of depth (0 slides freely; TressFX's default 0.4)", min=0.0,
                     soft_max=2.0)

    # where and from when
    cache_folder: bpy.props.StringProperty(
        name="Cache Folder", subtype="DIR_PATH", default="",
        description="Folder of the baked frames (frame_000001.npz, ...); empty: //hair_sim/<object name>/ "
                    "beside the .blend")
    use_start_frame: _bool("Own Start Frame", False, "Start the simulation at the frame here instead of the "
                           "scene's start")
    start_frame: _int("Start Frame", 1, "Frame of the rest pose, where the simulation starts (and resets)")


class HairPreviewObjectSettings(bpy.types.PropertyGroup):
    enabled: _bool("Preview", True, "Draw this object's hair in the Hair Preview (the overlay and "
                   "headless renders)")
    color_attribute: bpy.props.StringProperty(
        name="Colour Attribute",
        description="Attribute read as strand colour (point or curve domain); empty takes the first colour attribute",
        default="")

    # shading: Kajiya-Kay with TressFX's dual shifted highlights
    color_source: _enum("Colours From", (
        ("MATERIAL", "Material", "The colours and highlights of the object's hair material as Cycles and "
                                 "EEVEE render it (Principled Hair BSDF; a plain material gives the base "
                                 "colour only); the rows below where the material sets nothing"),
        ("OWN", "Own", "The colours and highlights below, whatever the object's material")),
        "MATERIAL", "Where the preview's hair colour and highlights come from; a colour attribute on the "
                    "strands still colours them either way")
    base_color: _colour("Base Colour", LOOK.base_color, "Hair colour where the hair has no colour attribute "
                        "(linear)")
    primary_tint: _colour("Primary Highlight", LOOK.primary_tint, "Tint of the primary (tip-ward) highlight, "
                          "times the light's colour: white keeps the light's own")
    primary_shift: _float("Primary Shift", LOOK.primary_shift, "Tangent shift of the primary highlight "
                          "toward the tip", soft_min=-0.5, soft_max=0.5)
    primary_exponent: _float("Primary Exponent", LOOK.primary_exponent, "Sharpness of the primary "
                             "highlight (higher: narrower)", min=0.0, soft_max=500.0)
    primary_strength: _float("Primary Strength", LOOK.primary_strength, "Brightness of the primary "
                             "highlight (0: off)", min=0.0, soft_max=2.0)
    secondary_tint: _colour("Secondary Highlight", LOOK.secondary_tint, "Tint of the secondary "
                            "(root-ward) highlight, times the hair's colour: white keeps the hair's own")
    secondary_shift: _float("Secondary Shift", LOOK.secondary_shift, "Tangent shift of the secondary "
                            "highlight toward the root", soft_min=-0.5, soft_max=0.5)
    secondary_exponent: _float("Secondary Exponent", LOOK.secondary_exponent, "Sharpness of the "
                               "secondary highlight (higher: narrower)", min=0.0, soft_max=500.0)
    secondary_strength: _float("Secondary Strength", LOOK.secondary_strength, "Brightness of the "
                               "secondary highlight (0: off)", min=0.0, soft_max=2.0)
    min_width_px: _float("Strand Width", LOOK.min_width_px, "Strands are drawn at least this many pixels "
                         "wide (coverage anti-aliasing fades the ones thinner in truth)",
                         min=0.0, soft_max=4.0, subtype="PIXEL")

    # shadows and ambient occlusion
    shadows: _bool("Shadows", LOOK.shadows, "Cast and receive approximated deep shadows")
    shadow_map_size: _enum("Shadow Map", [(str(n), f"{n} px", f"{n}x{n} texels per light")
                                          for n in SHADOW_MAP_SIZES],
                           str(FRAME.shadow_map_size), "Deep shadow map size per light; the frame uses "
                           "the largest its objects ask, halved in Draft, doubled in Final")
    ambient_occlusion: _bool("Ambient Occlusion", FRAME.ambient_occlusion, "Local ambient occlusion from "
                             "the strand density (the frame turns it on when any object asks)")

    # level of detail
    lod: _enum("Level of Detail", (
        ("AUTO", "Automatic", "By projected size on screen, with a blended band and hysteresis"),
        ("RASTER", "Strands", "Always every rasterized strand"),
        ("THINNED", "Thinned Strands", "Always the rasterized strands, a share of them widened by their "
                                       "width on screen"),
        ("VOLUME", "Volume", "Always the raymarched strand volume")),
        "AUTO", "Which renderer path draws this hair object: all strands, a thinned share or the volume")
    lod_raster_px: _float("Strands Above", LOOK.lod_raster_px, "Automatic: at or above this projected size "
                          "the strands are drawn", min=1.0, soft_max=4000.0, subtype="PIXEL")
    lod_volume_px: _float("Volume Below", LOOK.lod_volume_px, "Automatic: at or below this projected size "
                          "the volume is raymarched (in between, both are blended)",
                          min=0.0, soft_max=4000.0, subtype="PIXEL")
    lod_strands_per_px: _float("Strands per Pixel", LOOK.lod_strands_per_px, "Automatic and Thinned: draw "
                               "as few strands as keeps this many across each pixel, widened to the "
                               "groom's coverage (0: always every strand)", min=0.0, soft_max=64.0)
    lod_min_share: bpy.props.FloatProperty(
        name="Least Share", default=LOOK.lod_min_share, min=0.0, max=1.0, subtype="FACTOR",
        description="The thinned strands never drop below this share of the groom")
    volume_resolution: _enum("Volume Grid", [("0", "Automatic", "About one voxel per two pixels of the "
                                              "object on screen, 64 to 256 per side")]
                             + [(str(n), f"{n}\u00b3", f"{n} voxels per side") for n in VOLUME_RESOLUTIONS[1:]],
                             str(LOOK.volume_resolution), "Voxels per side of the far level of detail's grid")

    # the object's blend mode (files saved before 2026-12 store it as ``transparency``:
    # migrate_renamed moves it on load)
    blend_mode: _enum("Blend Mode", (
        ("AUTO", "Automatic", "Per-pixel linked lists when the hair has an opacity attribute below 1 "
                              "or coverage anti-aliasing is on"),
        ("OPAQUE", "Opaque", "Depth-tested opaque strands: no linked lists, no coverage anti-aliasing"),
        ("TRANSPARENT", "Transparent", "Always the per-pixel linked lists")),
        "AUTO", "How strands blend; the frame takes the most transparent mode its objects ask")

    # simulation
    simulation: bpy.props.PointerProperty(type=HairPreviewSimulationSettings, name="Simulation",
                                          description="This hair object's strand simulation settings")
    collider: _bool("Hair Collider", False, "Hair simulations push their strands out of this mesh")
    collider_shape: bpy.props.EnumProperty(
        name="Collider Shape", items=(
            ("FIELD", "Mesh", "A signed distance field of the evaluated mesh, rebuilt when it deforms"),
            ("CAPSULE", "Capsule", "A two-radius capsule fitted to the evaluated mesh: cheaper, rounder")),
        default="FIELD", description="What the simulation collides with for this mesh")
    collider_resolution: _int("Collider Resolution", 48, "Distance field nodes along the mesh's longest side "
                              "(48: ~4 mm on a head; 256^3 is 64 MiB)", min=8, max=256)


# Object settings stored under an old name in earlier files: old key -> current property.
RENAMED_OBJECT_SETTINGS = {"transparency": "blend_mode"}


def migrate_renamed(objects) -> int:
    """Move settings stored under an old name to the current property (the stored value as
    it is: an enum's index) through the registered group's ID-property access (every caller
    runs registered: the load handler, the verbs' ``open_blend``); returns how many values
    moved. A value already under the new name wins and the old one is dropped."""
    moved = 0
    for ob in objects:
        group = ob.hair_preview
        for old, new in RENAMED_OBJECT_SETTINGS.items():
            if old in group:
                if new not in group:
                    group[new] = group[old]
                    moved += 1
                del group[old]
    return moved


classes = (HairPreviewSceneSettings, HairPreviewSimulationSettings, HairPreviewObjectSettings)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.hair_preview = bpy.props.PointerProperty(type=HairPreviewSceneSettings)
    bpy.types.Object.hair_preview = bpy.props.PointerProperty(type=HairPreviewObjectSettings)


def unregister():
    del bpy.types.Object.hair_preview
    del bpy.types.Scene.hair_preview
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)


@contextlib.contextmanager
def registered():
    """The settings classes registered for the block (and unregistered after, if this
    registered them): the CLI verbs in the bpy module run without the add-on's registration,
    and a .blend's stored settings read only while their classes are registered."""
    if hasattr(bpy.types.Object, "hair_preview"):
        yield
        return
    register()
    try:
        yield
    finally:
        unregister()
