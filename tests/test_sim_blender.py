"""The strand simulation inside Blender (bpy module, headless): a Curves object's Simulation
settings into SimParams, the simulated frame in place of the evaluated curves wherever the
hair is read (sim_runtime through hair_export.object_strands), playback and scrubbing, the bake
(one point-cache file per frame) and what reads it -- export and the headless render -- and the
collider meshes. The numpy reference steps everything here (the Simulation panel's CPU solver)."""
import json
import math
import os
from dataclasses import replace

import bpy
import numpy as np
import pytest

from hair_preview.addon.jobs import sim_cache
from hair_preview.addon.blender import hair_export, hair_io, live_updates, sim_bake, sim_runtime, sim_scene
from hair_preview.addon.blender.sim_colliders import FieldCache
from hair_preview.addon.jobs.frame_files import read_exr
from hair_preview.addon.sim.params import PROFILES, blend
from hair_preview.addon.sim.sdf import sample_transformed
from hair_preview.addon.sim.simulation import Simulation
from hair_preview.addon.strands import HairError, StrandSet
from hair_preview.addon.formats import hair_format
from helpers import one_error_line, run_cli

STRANDS, POINTS, LENGTH = 200, 8, 0.15
END = 20
TRACKER = live_updates.TRACKER

pytestmark = pytest.mark.usefixtures("addon")


@pytest.fixture
def scene(empty_scene):
    sim_runtime.forget_all()
    TRACKER.clear()
    empty_scene.frame_start, empty_scene.frame_end = 1, END
    empty_scene.frame_set(1)
    yield empty_scene
    sim_runtime.forget_all()
    TRACKER.clear()


def comb(strands=STRANDS, points=POINTS, seed=0) -> StrandSet:
    """Strands growing sideways (+x) from a small patch, with thickness and colour."""
    rng = np.random.default_rng(seed)
    roots = np.zeros((strands, 3), np.float32)
    roots[:, 1:] = rng.uniform(-0.05, 0.05, (strands, 2))
    s = np.linspace(0.0, 1.0, points, dtype=np.float32)
    path = np.stack([s * LENGTH, 0.0 * s, 0.02 * s], -1)
    n = strands * points
    return StrandSet.from_counts((roots[:, None] + path[None]).reshape(-1, 3), points,
                                 thickness=rng.uniform(2e-4, 4e-4, n), color=rng.uniform(0.2, 0.8, (n, 3)))


def simulated_hair(name="Hair", animated=True):
    """A simulated Curves object; ``animated``: its transform keyframed (moves, turns, scaled)."""
    obj = hair_io.add_curves_object(comb(), name)
    obj.scale = (1.5, 1.5, 1.5)
    if animated:
        obj.keyframe_insert("location", frame=1)
        obj.keyframe_insert("rotation_euler", frame=1)
        obj.location, obj.rotation_euler = (0.1, 0.0, 0.05), (0.0, 0.0, math.radians(40.0))
        obj.keyframe_insert("location", frame=12)
        obj.keyframe_insert("rotation_euler", frame=12)
    sim = obj.hair_preview.simulation
    sim.enabled, sim.solver = True, "CPU"
    return obj


def read(obj, frame=None, scene=None):
    """The strands every reader gets at ``frame`` (the scene's current one when None)."""
    if frame is not None:
        (scene or bpy.context.scene).frame_set(frame)
    return hair_export.object_strands(obj, bpy.context.evaluated_depsgraph_get())


def unsimulated(obj):
    return hair_io.object_to_strands(obj, bpy.context.evaluated_depsgraph_get())


def segment_lengths(strands: StrandSet) -> np.ndarray:
    p = strands.points.reshape(-1, POINTS, 3)
    return np.linalg.norm(p[:, 1:] - p[:, :-1], axis=2)


def save(path):
    """Save the open file as ``path`` (it becomes the file's path: the cache folder's // is beside it)."""
    bpy.ops.wm.save_as_mainfile(filepath=str(path))


def bake(obj):
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.hair_preview.bake_simulation() == {"FINISHED"}


# ---- the live simulation ---------------------------------------------------------------------

def test_a_simulated_frame_moves_the_strands_and_keeps_the_evaluated_roots(scene):
    obj = simulated_hair()
    hair = read(obj, 10)
    evaluated = unsimulated(obj)
    roots = evaluated.offsets[:-1]
    assert np.array_equal(hair.offsets, evaluated.offsets)
    assert np.abs(hair.points - evaluated.points).max() > 0.02, "the strands lag and sag behind the animation"
    assert np.array_equal(hair.points[roots], evaluated.points[roots]), "the roots follow the animated scalp"
    for name in ("thickness", "color"):
        assert np.array_equal(getattr(hair, name), getattr(evaluated, name)), name
    rest = segment_lengths(evaluated)        # world lengths, the object's scale of 1.5 in them
    assert np.abs(segment_lengths(hair) - rest).max() < 1e-3 * rest.max(), "simulated in world space"
    assert sim_runtime.status(obj, scene) == "frame 10: simulated (numpy)"


def test_the_roots_follow_a_deforming_scalp_as_well_as_the_transform(scene):
    obj = simulated_hair(animated=False)
    tree = bpy.data.node_groups.new("Lift", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    inputs, outputs = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    lift = tree.nodes.new("GeometryNodeSetPosition")
    tree.links.new(inputs.outputs[0], lift.inputs["Geometry"])
    tree.links.new(lift.outputs["Geometry"], outputs.inputs[0])
    obj.modifiers.new("Lift", "NODES").node_group = tree
    offset = lift.inputs["Offset"]
    offset.keyframe_insert("default_value", frame=1)
    offset.default_value = (0.0, 0.0, 0.3)         # the whole groom rises 0.3 by frame 10
    offset.keyframe_insert("default_value", frame=10)
    rest = read(obj, 1)
    hair, evaluated = read(obj, 10), unsimulated(obj)
    roots = evaluated.offsets[:-1]
    assert np.allclose(evaluated.points[roots] - rest.points[roots], (0.0, 0.0, 0.3 * 1.5), atol=1e-5)
    assert np.array_equal(hair.points[roots], evaluated.points[roots])
    assert (hair.points[:, 2] < evaluated.points[:, 2] - 1e-3).sum() > STRANDS, "the strands trail behind"


def test_a_frame_asked_again_or_after_scrubbing_back_is_the_same(scene):
    obj = simulated_hair()
    first = read(obj, 10).points
    assert np.array_equal(read(obj, 10).points, first)
    read(obj, 3)
    assert np.array_equal(read(obj, 10).points, first)
    sim_runtime.forget_all()                    # replayed from the start in a fresh simulation
    assert np.array_equal(read(obj, 10).points, first)
    assert scene.frame_current == 10, "a replay comes back to the frame it was asked at"


def test_the_start_frame_is_the_rest_pose(scene):
    obj = simulated_hair()
    read(obj, 8)
    for frame in (1, 8):
        if frame == 8:
            obj.hair_preview.simulation.use_start_frame = True
            obj.hair_preview.simulation.start_frame = 8
        hair = read(obj, frame)
        assert np.array_equal(hair.points, unsimulated(obj).points), frame
    assert np.array_equal(read(obj, 5).points, unsimulated(obj).points), "before the start: the rest pose"
    assert not np.array_equal(read(obj, 9).points, unsimulated(obj).points)


def test_playback_steps_on_frame_change_and_a_jump_waits_for_the_timer(scene):
    obj = simulated_hair()
    key = obj.name_full
    TRACKER.strands(obj, bpy.context.evaluated_depsgraph_get())
    for frame in range(1, 6):                  # playing: each frame change steps once
        scene.frame_set(frame)
        entry = sim_runtime.RUNTIME[key]
        assert not sim_runtime.PENDING and (frame == 1 or entry.sim.frame == frame), frame
    assert TRACKER.records[key].dirty, "the frame change marked the simulated object"
    scene.frame_set(14)                        # a jump: its frames are replayed from a timer
    assert sim_runtime.PENDING == {key} and sim_runtime.RUNTIME[key].sim.frame == 5
    record = TRACKER.strands(obj, bpy.context.evaluated_depsgraph_get(), convert_now=False)
    assert np.array_equal(record.strands.points, unsimulated(obj).points), "while waiting: the rest pose"
    live_updates._convert_pending()            # the timer's work
    assert not sim_runtime.PENDING and sim_runtime.RUNTIME[key].sim.frame == 14 and scene.frame_current == 14
    assert np.array_equal(TRACKER.strands(obj, bpy.context.evaluated_depsgraph_get()).strands.points,
                          read(obj).points)


def test_a_gpu_failure_steps_on_with_the_numpy_reference_and_says_so(scene, monkeypatch):
    obj = simulated_hair()
    reference = read(obj, 8).points
    sim_runtime.forget_all()

    class FailingGpu(Simulation):
        """The reference, reporting itself as the GPU backend and failing as a GPU would at frame 4."""

        def __init__(self, *args, backend, **kwargs):
            super().__init__(*args, backend="numpy", **kwargs)
            self.backend = "numpy" if backend == "numpy" else "gpu"

        def step(self):
            if self.backend == "gpu" and self.frame == 4:
                raise RuntimeError("GL_OUT_OF_MEMORY (test)")
            return super().step()
    monkeypatch.setattr(sim_runtime, "Simulation", FailingGpu)
    monkeypatch.setattr(sim_runtime, "solver_backend", lambda settings: "auto")
    assert np.array_equal(read(obj, 8).points, reference)
    assert sim_runtime.status(obj, scene) == ("frame 8: simulated (numpy); the GPU solver failed "
                                              "(GL_OUT_OF_MEMORY (test)); the numpy reference steps instead")


# ---- settings --------------------------------------------------------------------------------

def test_the_settings_reach_sim_params_through_the_panels_properties(scene):
    obj = simulated_hair(animated=False)
    s = obj.hair_preview.simulation
    s.weight_dry, s.weight_wet, s.weight_stiff = 0.25, 0.75, 0.0
    assert sim_scene.sim_params(obj, scene, None) == replace(blend({"dry": 0.25, "wet": 0.75, "stiff": 0.0}),
                                                             collisions=True)
    wind = bpy.data.objects.new("Wind", None)
    scene.collection.objects.link(wind)
    wind.rotation_euler = (math.radians(90.0), 0.0, 0.0)           # its Z axis turned to -Y
    s.wind_object, s.wind_strength, s.wind_turbulence, s.wind_seed = wind, 4.0, 0.5, 7
    s.use_damping, s.damping, s.use_local_iterations, s.local_iterations = True, 0.125, True, 9
    s.use_substeps, s.substeps, s.use_gravity, s.gravity, s.collisions = True, 2, True, 5.0, False
    s.use_global_stiffness, s.global_stiffness = False, 0.875      # switched off: the blend's
    scene.unit_settings.scale_length = 0.5                          # a unit of half a metre
    depsgraph = bpy.context.evaluated_depsgraph_get()
    direction = sim_scene.wind_axis(obj, depsgraph)
    assert np.allclose(direction, (0.0, -1.0, 0.0), atol=1e-6)
    expected = replace(blend({"dry": 0.25, "wet": 0.75, "stiff": 0.0}), damping=0.125, local_iterations=9,
                       substeps=2, gravity=5.0, wind_direction=direction, wind_strength=4.0, wind_turbulence=0.5,
                       wind_seed=7, collisions=False, units_per_metre=2.0)
    assert expected.global_stiffness == pytest.approx(0.25 * PROFILES["dry"].global_stiffness
                                                      + 0.75 * PROFILES["wet"].global_stiffness)
    assert sim_scene.sim_params(obj, scene, direction) == expected
    read(obj, 4)
    assert sim_runtime.RUNTIME[obj.name_full].sim.groups[0].params == expected.clamped(1 / 24)[0]
    s.wind_object = None                                            # the vector again, in a new simulation
    read(obj, 4)
    assert sim_runtime.RUNTIME[obj.name_full].sim.groups[0].params.wind_direction == (1.0, 0.0, 0.0)
    s.weight_dry = s.weight_wet = 0.0
    with pytest.raises(HairError, match="object 'Hair': simulation: profile weights sum to 0"):
        read(obj, 5)
    assert sim_runtime.status(obj, scene).startswith("object 'Hair': simulation: profile weights sum to 0")


# ---- the bake ----------------------------------------------------------------------------------

def test_the_bake_writes_a_file_per_frame_and_is_read_instead_of_stepping(scene, tmp_path):
    obj = simulated_hair()
    save(tmp_path / "sim.blend")
    live = {f: read(obj, f).points for f in (1, 10, END)}
    bake(obj)
    folder = tmp_path / "hair_sim" / "Hair"
    assert sorted(os.listdir(folder)) == [f"frame_{f:06d}.npz" for f in range(1, END + 1)]
    for frame, points in live.items():
        assert np.array_equal(read(obj, frame).points, points), frame
    assert sim_runtime.status(obj, scene) == f"frame {END}: baked ({END} frames in the cache)"
    obj.hair_preview.simulation.wind_strength = 20.0        # the live simulation changes, the bake holds
    assert np.array_equal(read(obj, 10).points, live[10])
    depsgraph = bpy.context.evaluated_depsgraph_get()
    assert not np.array_equal(sim_runtime.simulated_positions(obj, depsgraph, use_bake=False),
                              sim_runtime.baked_positions(obj, depsgraph))
    assert bpy.ops.hair_preview.free_simulation_bake() == {"FINISHED"}
    assert os.listdir(folder) == []
    assert not np.array_equal(read(obj, 10).points, live[10]), "freed: the live simulation again"


def test_a_failed_bake_leaves_the_earlier_one_and_a_shorter_one_leaves_no_stale_frames(scene, tmp_path,
                                                                                         monkeypatch):
    obj = simulated_hair()
    save(tmp_path / "sim.blend")
    bake(obj)
    folder = tmp_path / "hair_sim" / "Hair"
    before = {name: (folder / name).read_bytes() for name in os.listdir(folder)}
    obj.hair_preview.simulation.wind_strength = 20.0
    written = []

    def failing(tmp, path, points, offsets, frame):
        if len(written) == 5:
            raise HairError("disk full (test)", path)
        written.append(frame)
        sim_cache.write_frame(tmp, path, points, offsets, frame)
    monkeypatch.setattr(sim_bake, "write_frame", failing)
    with pytest.raises(RuntimeError, match="disk full"):
        bpy.ops.hair_preview.bake_simulation()
    assert {name: (folder / name).read_bytes() for name in os.listdir(folder)} == before, "nothing replaced"
    monkeypatch.undo()
    scene.frame_end = 12
    bake(obj)
    assert sorted(os.listdir(folder)) == [f"frame_{f:06d}.npz" for f in range(1, 13)]
    assert (folder / "frame_000012.npz").read_bytes() != before["frame_000012.npz"], "baked again, with wind"


def test_a_baked_frame_of_other_hair_or_no_frame_at_all_is_refused_naming_the_file(tmp_path):
    hair = comb(strands=4)
    path = sim_cache.frame_path(str(tmp_path), 3)
    assert path.endswith("frame_000003.npz") and sim_cache.frame_path("x", -2).endswith("frame_-000002.npz")
    sim_cache.write_frame(path, path, hair.points, hair.offsets, 3)
    assert np.array_equal(sim_cache.read_frame(path, hair.offsets, 3), hair.points)
    with pytest.raises(HairError, match=r"baked from 4 strands of 32 points; the hair has 3 of 24 now: free the bake"):
        sim_cache.read_frame(path, hair.offsets[:4], 3)
    with pytest.raises(HairError, match="not baked hair frame 4"):
        sim_cache.read_frame(path, hair.offsets, 4)
    (tmp_path / "frame_000005.npz").write_bytes(b"not a zip")
    with pytest.raises(HairError, match="not a baked hair frame") as error:
        sim_cache.read_frame(str(tmp_path / "frame_000005.npz"), hair.offsets, 5)
    assert error.value.path == str(tmp_path / "frame_000005.npz")
    assert sorted(sim_cache.frame_files(str(tmp_path))) == [3, 5]


def test_a_bake_needs_a_saved_file_for_its_relative_folder(scene):
    obj = simulated_hair()
    with pytest.raises(HairError, match="relative to the .blend, which is not saved yet"):
        sim_bake.bake(obj, scene)


# ---- what reads the bake: export and the headless render ------------------------------------------

def _camera_and_sun(scene):
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = (0.15, -1.0, 0.0), (math.radians(90.0), 0.0, 0.0)
    scene.camera = cam
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    scene.collection.objects.link(sun)
    sun.rotation_euler = (math.radians(40.0), math.radians(20.0), math.radians(30.0))
    obj = scene.objects["Hair"]
    obj.hair_preview.lod = "RASTER"


def test_export_and_render_of_a_baked_frame(scene, tmp_path):
    obj = simulated_hair()
    _camera_and_sun(scene)
    blend_path = tmp_path / "sim.blend"
    save(blend_path)
    bake(obj)
    scene.frame_set(10)
    cached = sim_cache.read_frame(str(tmp_path / "hair_sim" / "Hair" / "frame_000010.npz"),
                                  unsimulated(obj).offsets, 10)
    world = StrandSet(points=cached, offsets=unsimulated(obj).offsets).transformed(np.array(obj.matrix_world))

    out = tmp_path / "f10.hair"
    res = run_cli("export", blend_path, out, "--frame", 10)
    assert res.returncode == 0, res.stderr
    exported = hair_format.read(str(out)).strands
    assert np.array_equal(exported.points, world.points), "the baked frame, object to world, bit for bit"
    assert np.array_equal(exported.thickness, unsimulated(obj).thickness)

    def render(name, *extra):
        exr = tmp_path / f"{name}.exr"
        res = run_cli("render", blend_path, "--out", exr, "--width", 64, "--height", 48, "--report",
                      tmp_path / f"{name}.json", *extra)
        assert res.returncode == 0, res.stderr
        channels = read_exr(str(exr))
        return np.stack([channels[c] for c in "RGBA"], axis=-1)

    baked = render("baked", "--frame", 10)
    start = render("start", "--frame", 1)
    assert baked[..., 3].sum() > 1.0 and start[..., 3].sum() > 1.0
    assert not np.array_equal(baked, start)
    assert json.loads((tmp_path / "baked.json").read_text())["strands"] == STRANDS
    sim_bake.free_bake(obj)
    assert np.array_equal(render("replayed", "--frame", 10), baked), "headless replay = the bake"
    obj.hair_preview.simulation.enabled = False
    save(blend_path)
    assert not np.array_equal(render("unsimulated", "--frame", 10), baked)


def test_frame_is_a_blend_option_within_blenders_range(tmp_path):
    hair = tmp_path / "x.hair"
    hair_format.write(str(hair), comb(strands=4))
    one_error_line(run_cli("render", hair, "--out", tmp_path / "x.exr", "--frame", 2), "--frame", ".blend input only")
    one_error_line(run_cli("export", tmp_path / "x.blend", tmp_path / "y.hair", "--frame", 2_000_000), "--frame",
                   "outside Blender's")
    assert sorted(os.listdir(tmp_path)) == ["x.hair"]


# ---- colliders -------------------------------------------------------------------------------

def test_collider_meshes_become_fields_or_two_radius_capsules_in_world_space(scene):
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, location=(1.0, 2.0, 3.0))
    ball = bpy.context.active_object
    bpy.ops.mesh.primitive_cylinder_add(radius=0.1, depth=1.0, location=(0.0, 0.0, 0.0),
                                        rotation=(0.0, math.radians(90.0), 0.0))
    rod = bpy.context.active_object
    rod.scale = (1.0, 1.0, 2.0)            # 2 m along its local Z: world X
    for o in (ball, rod):
        o.hair_preview.collider = True
    rod.hair_preview.collider_shape = "CAPSULE"
    depsgraph = bpy.context.evaluated_depsgraph_get()
    objects = sim_scene.collider_objects(scene)
    assert [o.name for o in objects] == ["Cylinder", "Sphere"]
    capsules, fields = FieldCache().colliders(objects, depsgraph)
    assert [f.name for f in fields] == ["Sphere"] and capsules.shape == (1, 8)
    probe = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.6]], np.float32)
    distance, _ = sample_transformed(fields[0].field, fields[0].world_to_local, probe)
    assert distance[0] == pytest.approx(-0.5, abs=0.04) and distance[1] == pytest.approx(0.1, abs=0.02)   # facets
    row = capsules[0]
    ends = sorted([row[0], row[4]])
    assert np.allclose(row[[1, 2, 5, 6]], 0.0, atol=1e-4) and ends[0] < -0.7 and ends[1] > 0.7
    assert 0.1 - 1e-4 <= min(row[3], row[7]) and max(row[3], row[7]) <= 0.1 * math.sqrt(2) + 1e-4


def test_a_collider_pushes_the_strands_out(scene):
    obj = simulated_hair(animated=False)
    obj.scale = (1.0, 1.0, 1.0)
    rest, hanging = (read(obj, f).points.reshape(-1, POINTS, 3) for f in (1, END))
    moved = np.linalg.norm(hanging - rest, axis=2).mean(axis=0)
    k = int(np.argmax(moved))                                   # where the strands come to hang
    centre, radius = hanging[:, k].mean(axis=0), float(min(0.03, 0.4 * moved[k]))
    bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, location=centre)
    bpy.context.active_object.hair_preview.collider = True

    def inside(hair):
        tips = hair.points.reshape(-1, POINTS, 3)[:, 1:].reshape(-1, 3)
        return np.linalg.norm(tips - centre, axis=1) < radius - 1e-3
    assert not inside(read(obj, 1)).any(), "the rest pose is outside the ball"
    obj.hair_preview.simulation.collisions = False
    assert inside(read(obj, END)).sum() > 20, "without collisions the strands fall through the ball"
    obj.hair_preview.simulation.collisions = True
    hair = read(obj, END)
    assert not inside(hair).any()
    assert hair.points[:, 2].min() < centre[2], "they hang beside it"
