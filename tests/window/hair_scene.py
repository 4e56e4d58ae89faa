"""Scenes for the real windows (Blender 3.4 and 4.3 alike, inside Blender): hair, a cube in
front of it, one 3D view filling the window with Blender's overlays off, and the add-on.

3.4's Curves has no ``add_curves()``, so hair is built as a mesh of loose edges converted to a
legacy curve and then to Curves (its cost grows with the square of the strand count: ~0.3 s for
3,000 strands, ~14 min for 137k) or as legacy particle hair (137k strands in under a second)."""
import json
import math
import os
import sys
import traceback

import bpy
import numpy as np

CURTAIN = dict(width=2.0, top=1.0, length=1.5, radius=0.0025)  # metres; the view frames this


def redraw(times: int = 2) -> None:
    """Draw the window and swap it onto the X screen ``times`` times."""
    window = bpy.context.window_manager.windows[0]
    with bpy.context.temp_override(window=window):
        bpy.ops.wm.redraw_timer(type="DRAW_WIN_SWAP", iterations=times)


def addon_module() -> str:
    """The add-on's module name: the 4.3 extension's, or the legacy ``hair_preview`` (enabled
    here from the checkout linked on sys.path)."""
    import addon_utils
    for addon in bpy.context.preferences.addons:
        if addon.module.split(".")[-1] == "hair_preview":
            return addon.module
    addon_utils.enable("hair_preview", default_set=True, handle_error=lambda exc: traceback.print_exc())
    if "hair_preview" not in bpy.context.preferences.addons:
        raise RuntimeError("the add-on hair_preview did not enable (see the traceback above)")
    return "hair_preview"


def clear_scene():
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)


def curtain_points(strands: int, points: int, seed: int = 1) -> np.ndarray:
    """Wavy strands hanging from a line along X at z = top: (strands, points, 3) float32."""
    rng = np.random.default_rng(seed)
    half = CURTAIN["width"] / 2
    roots = np.stack([rng.uniform(-half, half, strands), rng.uniform(-0.15, 0.15, strands),
                      np.full(strands, CURTAIN["top"])], axis=1)
    s = np.linspace(0.0, 1.0, points)[None, :]
    phase = rng.uniform(0, 2 * math.pi, (strands, 1))
    wave = np.stack([0.04 * np.sin(9 * s + phase), 0.04 * np.cos(7 * s + phase),
                     -CURTAIN["length"] * s * rng.uniform(0.8, 1.0, (strands, 1))], axis=2)
    return (roots[:, None, :] + wave).astype(np.float32)


def add_curves_hair(name: str, strands: int, points: int, seed: int = 1):
    """A Curves object holding the curtain (mesh loose edges → curve → Curves)."""
    pts = curtain_points(strands, points, seed)
    index = np.arange(strands * points).reshape(strands, points)
    edges = np.stack([index[:, :-1].ravel(), index[:, 1:].ravel()], axis=1).astype(np.int32)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(strands * points)
    mesh.vertices.foreach_set("co", pts.ravel())
    mesh.edges.add(len(edges))
    mesh.edges.foreach_set("vertices", edges.ravel())
    mesh.update()
    obj = _link(bpy.data.objects.new(name, mesh))
    select_only(obj)
    bpy.ops.object.convert(target="CURVE")
    bpy.ops.object.convert(target="CURVES")
    obj = bpy.context.view_layer.objects.active
    curves = obj.data
    radius = curves.attributes.get("radius") or curves.attributes.new("radius", "FLOAT", "POINT")
    radius.data.foreach_set("value", np.full(len(curves.points), CURTAIN["radius"], np.float32))
    curves.update_tag()
    return obj


def add_particle_hair(name: str, strands: int, display_step: int = 4, radius: float = CURTAIN["radius"],
                      seed: int = 1):
    """A plane under the curtain's roots growing ``strands`` legacy hair particles downward,
    2**display_step segments each, ``radius`` (m) thick."""
    bpy.ops.mesh.primitive_plane_add(size=1.0, location=(0.0, 0.0, CURTAIN["top"]))
    emitter = bpy.context.view_layer.objects.active
    emitter.name = name
    emitter.scale = (CURTAIN["width"], 0.3, 1.0)
    emitter.rotation_euler = (math.pi, 0.0, 0.0)  # normals down: the hair hangs
    modifier = emitter.modifiers.new("hair", "PARTICLE_SYSTEM")
    settings = modifier.particle_system.settings
    settings.type = "HAIR"
    settings.count = strands
    settings.hair_length = CURTAIN["length"]
    settings.display_step = settings.render_step = display_step
    settings.use_advanced_hair = True
    settings.brownian_factor = 0.02
    settings.root_radius, settings.tip_radius, settings.radius_scale = 1.0, 1.0, radius
    modifier.particle_system.seed = seed
    return emitter


def hide_native(obj) -> None:
    """Keep Blender's own drawing of a Curves object out of the picture (bounds only, which are
    an overlay of Blender's, off here): what is left of the hair in the 3D view is the add-on's.
    (Particle hair has no such switch: its display method None also empties what the add-on
    reads.)"""
    obj.display_type = "BOUNDS"


def add_cube(location=(-0.35, -0.6, 0.3), size=0.35, color=(1.0, 0.0, 0.0, 1.0)):
    """A cube between the view and the left part of the hair, in a flat colour of its own."""
    bpy.ops.mesh.primitive_cube_add(size=size, location=location)
    cube = bpy.context.view_layer.objects.active
    cube.name = "Occluder"
    cube.color = color
    return cube


def move_points(obj, offset) -> None:
    """Shift every point of a Curves object (its data, not its transform)."""
    curves = obj.data
    positions = np.empty(len(curves.points) * 3, np.float32)
    curves.attributes["position"].data.foreach_get("vector", positions)
    positions.reshape(-1, 3)[:] += np.asarray(offset, np.float32)
    curves.attributes["position"].data.foreach_set("vector", positions)
    curves.update_tag()


def view3d(window):
    """The window's 3D view: (area, region, space)."""
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    return area, region, area.spaces.active


def fill_window(window):
    """Make the 3D view the whole window (headers and tool bars hidden): (area, region, space)."""
    area, region, _space = view3d(window)
    with bpy.context.temp_override(window=window, area=area, region=region):
        bpy.ops.screen.screen_full_area(use_hide_panels=True)
    return view3d(window)


BACKGROUND = (0.05, 0.05, 0.05)  # the theme's gradient is dithered afresh every redraw


def plain_view(space, shading="SOLID", flat=True):
    """No grid, gizmos, text or outlines, a plain background, no temporal anti-aliasing (it
    changes pixels redraw after redraw); a perspective front view of the curtain.
    ``flat``: Solid shading in flat object colours (the cube one exact colour)."""
    bpy.context.preferences.system.viewport_aa = "OFF"
    space.overlay.show_overlays = False
    space.show_gizmo = False
    space.shading.type = shading
    if shading == "SOLID" and flat:
        space.shading.light = "FLAT"
        space.shading.color_type = "OBJECT"
        space.shading.show_object_outline = False
        space.shading.show_cavity = space.shading.show_shadows = False
        space.shading.background_type = "VIEWPORT"
        space.shading.background_color = BACKGROUND
    space.lens = 50.0
    space.clip_start, space.clip_end = 0.05, 100.0
    r3d = space.region_3d
    r3d.view_perspective = "PERSP"
    r3d.view_location = (0.0, 0.0, CURTAIN["top"] - CURTAIN["length"] / 2)
    r3d.view_rotation = (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)  # front: looking along +Y
    r3d.view_distance = 2.0


def region_crop(shot: np.ndarray, window, region) -> np.ndarray:
    """The region's pixels out of a screenshot of the whole X screen (row 0 at the top)."""
    height = shot.shape[0]
    top = height - (window.y + region.y + region.height)
    left = window.x + region.x
    return shot[top:top + region.height, left:left + region.width]


def view_of(region, space) -> dict:
    """What the renderer needs to draw this region's view: matrices (row-major lists) and size."""
    r3d = space.region_3d
    return dict(view_matrix=[list(row) for row in r3d.view_matrix],
                projection=[list(row) for row in r3d.window_matrix],
                width=region.width, height=region.height)


def _link(obj):
    bpy.context.scene.collection.objects.link(obj)
    return obj


def select_only(obj) -> None:
    """Only ``obj`` selected and active, for operators that act on the selection."""
    for other in bpy.context.scene.objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


class TimerSteps:
    """A script's steps run from a bpy timer, one per tick (Blender redraws between them):
    ``run()`` yields the delay before the next; once it ends or raises, ``facts`` (with
    ``finished`` or ``error``) go to OUT/result.json and Blender exits at once (no quit.blend,
    no GPU teardown, slow on lavapipe)."""

    def __init__(self, out: str):
        self.out = out
        self.steps = self.run()

    def tick(self):
        try:
            return next(self.steps)
        except StopIteration:
            self.facts["finished"] = True
        except Exception:  # noqa: BLE001 - written to the result, which the host reads
            self.facts["error"] = traceback.format_exc()
            print(self.facts["error"], file=sys.stderr)
        os.makedirs(self.out, exist_ok=True)
        with open(os.path.join(self.out, "result.json"), "w") as handle:
            json.dump(self.facts, handle, indent=1, default=str)
        sys.stdout.flush()
        os._exit(0)
