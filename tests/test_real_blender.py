"""Real Blenders take the zip `make extension` builds: 4.3.2 (Debian trixie, Python 3.13, as
blender.org builds 5.1+) and 5.2.2 LTS (Debian unstable, Python 3.14, as distributions build it),
each in the chroot `make blender-chroot` builds. Each validates the zip, installs it, and runs
every CLI verb through ``blender -b -c hair_preview`` — the EXR written by the child Python,
``regress`` from its baselines to a pass and a failure and ``report --quick`` with no pip step
(FLIP from the bundled flip-evaluator where a wheel exists, numpy's on Python 3.14) — and a
simulated groom's frames through export and render, with the add-on's handlers live."""
import glob
import json
import os
import shutil
import subprocess
import tempfile

import numpy as np
import pytest

from hair_preview.addon.jobs.frame_files import read_exr
from hair_preview.addon.formats import hair_format, tressfx
from helpers import REPO

TOOL = os.path.join(REPO, "tools", "blender-chroot")
STRANDS, POINTS = 500, 8
# Blender version: (chroot suite, its Python, the FLIP that runs inside it)
BLENDERS = {"4.3": ("trixie", "3.13", "flip-evaluator"), "5.2": ("sid", "3.14", "numpy")}


@pytest.fixture(scope="module", params=list(BLENDERS))
def version(request):
    return request.param


@pytest.fixture(scope="module")
def chroot(version):
    if os.geteuid() != 0:
        pytest.skip(f"the Blender {version} chroot needs root (chroot, mounts)")
    found = subprocess.run([TOOL, "--suite", BLENDERS[version][0], "path"], capture_output=True, text=True)
    if found.returncode != 0:
        how = "`make blender-chroot` builds it" if shutil.which("debootstrap") or shutil.which("apt-get") \
            else "building it needs debootstrap, and this machine has no apt-get to install it"
        pytest.skip(f"{found.stderr.strip().removeprefix('error: ')}: {how}")
    return found.stdout.strip()


@pytest.fixture(scope="module")
def work(chroot):
    """A folder in the chroot's /tmp: (path here, path inside)."""
    here = tempfile.mkdtemp(prefix="hair-preview-test-", dir=os.path.join(chroot, "tmp"))
    yield here, "/tmp/" + os.path.basename(here)
    shutil.rmtree(here, ignore_errors=True)


@pytest.fixture(scope="module")
def blender(work, version):
    """Run the chroot's ``blender ARGS`` with a fresh user folder (HOME) of this module's own."""
    inside = work[1]

    def run(*args, timeout=300):
        return subprocess.run([TOOL, "--suite", BLENDERS[version][0], "run", "--", "env", f"HOME={inside}/home",
                               "blender", *map(str, args)], capture_output=True, text=True, timeout=timeout)
    return run


@pytest.fixture(scope="module")
def installed(work, blender):
    built = subprocess.run(["make", "--no-print-directory", "extension"], cwd=REPO,
                           capture_output=True, text=True, timeout=900)
    assert built.returncode == 0, built.stdout[-2000:] + built.stderr[-2000:]
    zips = glob.glob(os.path.join(REPO, "dist", "hair_preview-*-linux_x64.zip"))
    assert len(zips) == 1, zips
    shutil.copy(zips[0], os.path.join(work[0], "hair_preview.zip"))
    zip_inside = f"{work[1]}/hair_preview.zip"
    return (blender("--command", "extension", "validate", zip_inside),
            blender("--command", "extension", "install-file", "-r", "user_default", "-e", zip_inside))


def test_the_zip_validates_and_installs_with_its_pythons_wheels(installed, work, version):
    validate, install = installed
    assert validate.returncode == 0, validate.stdout + validate.stderr
    assert install.returncode == 0 and 'Installed "hair_preview"' in install.stdout, install.stdout + install.stderr
    assert "incompatible" not in install.stdout + install.stderr, install.stdout + install.stderr
    extensions = os.path.join(work[0], "home", ".config", "blender", version, "extensions")
    assert os.path.isfile(os.path.join(extensions, "user_default", "hair_preview", "blender_manifest.toml"))
    python = BLENDERS[version][1]
    site = os.path.join(extensions, ".local", "lib", f"python{python}", "site-packages")
    flip = BLENDERS[version][2] == "flip-evaluator"
    tag = python.replace(".", "")
    for module in ("OpenEXR", "moderngl/mgl", "glcontext/egl"):
        assert glob.glob(os.path.join(site, module + f".cpython-{tag}-*.so")), module
    assert bool(glob.glob(os.path.join(site, "flip_evaluator", "nbflip*.so"))) == flip, \
        "flip-evaluator where a wheel exists, and only there"


def _ok(res):
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return res


@pytest.fixture(scope="module")
def demo(installed, work, blender):
    """The demo groom built and exported by the real Blender: (.blend, .hair) paths here."""
    here, inside = work
    _ok(blender("-b", "-c", "hair_preview", "demo-scene", f"{inside}/demo.blend",
                "--strands", STRANDS, "--points", POINTS, "--style", "wavy"))
    _ok(blender("-b", "-c", "hair_preview", "export", f"{inside}/demo.blend", f"{inside}/demo.hair"))
    return os.path.join(here, "demo.blend"), os.path.join(here, "demo.hair")


def test_demo_scene_and_export_write_the_groom(demo):
    blend, hair = demo
    with open(blend, "rb") as handle:
        head = handle.read(7)
    assert head == b"BLENDER" or head[:4] == b"\x28\xb5\x2f\xfd", head   # 5.2 saves zstd-compressed
    exported = hair_format.read(hair)
    assert (exported.strands.strand_count, exported.strands.point_count) == (STRANDS, STRANDS * POINTS)
    assert exported.format == "hair-extended"


def test_info_and_convert_read_and_write_hair(demo, work, blender):
    here, inside = work
    out = _ok(blender("-b", "-c", "hair_preview", "info", f"{inside}/demo.hair")).stdout
    info = json.loads(next(line for line in out.splitlines() if line.startswith("{")))  # and Blender's banner
    assert (info["format"], info["strands"], info["points"]) == ("hair-extended", STRANDS, STRANDS * POINTS)
    _ok(blender("-b", "-c", "hair_preview", "convert", f"{inside}/demo.hair", f"{inside}/plain.hair", "--plain"))
    plain = hair_format.read(os.path.join(here, "plain.hair"))
    assert plain.format == "hair" and plain.strands.point_count == STRANDS * POINTS
    np.testing.assert_array_equal(plain.strands.points, hair_format.read(demo[1]).strands.points)


def test_export_and_convert_write_tressfx(demo, work, blender):
    """The TressFX writer from the installed zip: a .blend's hair to .tfx (Y up, centimetres,
    resampled 8 -> 16 on the spline) with its .tfxproj, and a .hair converted as it is."""
    here, inside = work
    _ok(blender("-b", "-c", "hair_preview", "export", f"{inside}/demo.blend", f"{inside}/demo.tfx",
                "--vertices", "16", "--smooth", "--project"))
    asset = tressfx.read_tfx(os.path.join(here, "demo.tfx"))
    assert asset.version == 4 and (asset.strands.points_per_strand == 16).all()
    hair = hair_format.read(demo[1]).strands
    roots = hair.points[hair.offsets[:-1]]
    np.testing.assert_allclose(asset.strands.points[::16], np.c_[roots[:, 0], roots[:, 2], -roots[:, 1]] * 100,
                               atol=1e-3)
    assert tressfx.read_tfxproj(os.path.join(here, "demo.tfxproj"))[0].strand_count == STRANDS
    _ok(blender("-b", "-c", "hair_preview", "convert", f"{inside}/demo.hair", f"{inside}/as_is.tfx"))
    np.testing.assert_array_equal(tressfx.read_tfx(os.path.join(here, "as_is.tfx")).strands.points, hair.points)


def test_render_writes_the_exr_through_the_child_python(demo, work, blender):
    here, inside = work
    _ok(blender("-b", "-c", "hair_preview", "render", f"{inside}/demo.blend", "--out", f"{inside}/f.exr",
                "--png", f"{inside}/f.png", "--report", f"{inside}/f.json", "--width", 160, "--height", 90,
                "--lod", "raster"))   # this small a frame would draw the volume LoD: the strands' AOVs are checked
    channels = read_exr(os.path.join(here, "f.exr"))
    assert {"R", "G", "B", "A", "Z", "coverage", "shadow", "fragments"} <= set(channels)
    for name, image in channels.items():
        assert image.shape == (90, 160) and image.dtype == np.float32 and np.isfinite(image).all(), name
    alpha = channels["A"]
    assert alpha.max() > 0.5 and 0.01 < alpha.mean() < 0.9, "the demo groom should cover part of the frame"
    assert (channels["R"][alpha == 0] == 0).all() and channels["Z"][alpha == 0].min() >= 1e9
    assert channels["fragments"].max() >= 1
    with open(os.path.join(here, "f.png"), "rb") as handle:
        png = handle.read()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 1000
    with open(os.path.join(here, "f.json")) as handle:
        report = json.load(handle)
    assert (report["width"], report["height"], report["strands"]) == (160, 90, STRANDS)
    ran = {entry["name"] for entry in report["passes"] if entry["ran"]}
    assert {"light_depth_maps", "strand_fragment_lists"} <= ran


@pytest.mark.parametrize("verb, message", [
    (["info", "{inside}/missing.hair"], "{inside}/missing.hair: no such file"),
    (["render", "{inside}/demo.blend", "--out", "{inside}/no/dir/x.exr"], "output folder does not exist"),
])
def test_bad_input_exits_2_with_one_line(demo, work, blender, verb, message):
    inside = work[1]
    res = blender("-b", "-c", "hair_preview", *[a.format(inside=inside) for a in verb])
    assert res.returncode == 2, res.stdout[-2000:] + res.stderr[-2000:]
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message.format(inside=inside) in lines[0], \
        res.stderr
    assert not os.path.exists(os.path.join(work[0], "no"))


RED_LOOK = r'''
import sys
import bpy
for obj in bpy.data.objects:
    if obj.type == "CURVES":
        obj.hair_preview.base_color = (0.8, 0.05, 0.02)
        for attribute in obj.data.attributes:
            if attribute.data_type == "FLOAT_COLOR":
                attribute.data.foreach_set("color", [0.8, 0.05, 0.02, 1.0] * len(attribute.data))
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[-1])
'''


def test_regress_updates_passes_fails_a_changed_look_and_merges(demo, work, blender, version):
    """``blender -b SCENE.blend -c hair_preview regress``, all inside Blender with no pip step: the
    scene Blender opened is the one rendered; --update writes the baselines; the same scene
    passes against them, the groom recoloured red (its colour attribute) fails with its FLIP map; the result says which FLIP
    ran; regress-merge joins the results."""
    here, inside = work
    size = ["--width", 64, "--height", 36]
    _ok(blender("-b", f"{inside}/demo.blend", "-c", "hair_preview", "regress", "--baseline", f"{inside}/base",
                "--update", "--frame", 1, "--frame", 2, *size, "--out", f"{inside}/pictures"))
    assert sorted(os.listdir(os.path.join(here, "base"))) == ["Camera.000001.exr", "Camera.000002.exr",
                                                                "baseline.json"]
    _ok(blender("-b", f"{inside}/demo.blend", "-c", "hair_preview", "regress", "--baseline", f"{inside}/base",
                "--frame", 1, "--frame", 2, *size, "--result", f"{inside}/same.json", "--out", f"{inside}/same"))
    with open(os.path.join(here, "same.json")) as handle:
        same = json.load(handle)
    assert same["flip_implementation"].startswith(BLENDERS[version][2]), same["flip_implementation"]
    assert [s["passed"] for s in same["shots"]] == [True, True] and all(s["mean_flip"] < 1e-3 for s in same["shots"])

    with open(os.path.join(here, "red_look.py"), "w") as handle:
        handle.write(RED_LOOK)
    _ok(blender("-b", f"{inside}/demo.blend", "--python", f"{inside}/red_look.py", "--", f"{inside}/red.blend"))
    res = blender("-b", f"{inside}/red.blend", "-c", "hair_preview", "regress", "--baseline", f"{inside}/base",
                  "--frame", 1, *size, "--result", f"{inside}/red.json", "--out", f"{inside}/red")
    assert res.returncode == 1, res.stdout[-2000:] + res.stderr[-2000:]
    with open(os.path.join(here, "red.json")) as handle:
        red = json.load(handle)
    # the red groom fails; the head (the demo draws its meshes) covers part of the frame the hair held
    assert [s["passed"] for s in red["shots"]] == [False] and red["shots"][0]["mean_flip"] > 0.03, red["shots"]
    assert os.path.getsize(os.path.join(here, "red", "failures", "Camera.000001_flip.png")) > 0

    merged = _ok(blender("-b", "-c", "hair_preview", "regress-merge", f"{inside}/same.json", "--junit",
                         f"{inside}/r.xml"))
    assert "2 of 2 shots passed" in merged.stdout and os.path.getsize(os.path.join(here, "r.xml")) > 0
    merged = blender("-b", "-c", "hair_preview", "regress-merge", f"{inside}/red.json")
    assert merged.returncode == 1 and "0 of 1 shots passed" in merged.stdout, merged.stdout[-2000:] + merged.stderr


def test_report_quick_runs_inside_blender(demo, work, blender, version):
    """``report --quick`` of the demo scene in Blender's own Python: no matplotlib, FLIP from
    the bundled package or numpy, the page, its SVG plot and every row's pictures written."""
    here, inside = work
    _ok(blender("-b", "-c", "hair_preview", "report", f"{inside}/demo.blend", "--out", f"{inside}/report",
                "--quick", "--width", 96, "--height", 54, timeout=900))
    folder = os.path.join(here, "report")
    with open(os.path.join(folder, "report.json")) as handle:
        report = json.load(handle)
    assert report["flip_implementation"].startswith(BLENDERS[version][2]), report["flip_implementation"]
    assert report["rows"] and all(np.isfinite(r["flip"]) and 0 <= r["flip"] <= 1 for r in report["rows"])
    with open(os.path.join(folder, "index.html")) as handle:
        page = handle.read()
    assert "error_vs_time.svg" in page and report["flip_implementation"] in page
    assert os.path.getsize(os.path.join(folder, "error_vs_time.svg")) > 1000


def test_simulate_steps_the_exported_groom(demo, work, blender):
    here, inside = work
    _ok(blender("-b", "-c", "hair_preview", "simulate", f"{inside}/demo.hair", "--frames", 6, "--motion", "shake",
                "--backend", "numpy", "--out", f"{inside}/sim.npz", "--report", f"{inside}/sim.json"))
    frames = np.load(os.path.join(here, "sim.npz"))
    with open(os.path.join(here, "sim.json")) as handle:
        report = json.load(handle)
    assert frames["points"].shape == (7, STRANDS * POINTS, 3) and np.isfinite(frames["points"]).all()
    assert len(report["frames"]) >= 6 and report["backend"] == "numpy"
    moved = np.abs(frames["points"][-1] - frames["points"][0]).max()
    assert moved > 0, "the shaken groom did not move"


SIM_SCENE = r'''
import sys
import bpy
import numpy as np
out, simulate = sys.argv[-2], sys.argv[-1] == "on"
bpy.data.objects.remove(bpy.data.objects["Cube"])
strands, points = 200, 8
rng = np.random.default_rng(0)
roots = np.zeros((strands, 3), np.float32)
roots[:, 1:] = rng.uniform(-0.5, 0.5, (strands, 2))
path = np.stack([np.linspace(0.0, 1.5, points), np.zeros(points), np.zeros(points)], -1).astype(np.float32)
curves = bpy.data.hair_curves.new("Hair")
curves.add_curves([points] * strands)
curves.attributes["position"].data.foreach_set("vector", (roots[:, None] + path[None]).ravel())
obj = bpy.data.objects.new("Hair", curves)
bpy.context.scene.collection.objects.link(obj)
obj.keyframe_insert("location", frame=1)
obj.location = (1.0, 0.0, 0.5)
obj.keyframe_insert("location", frame=12)
obj.hair_preview.simulation.enabled = simulate
obj.hair_preview.simulation.solver = "CPU"
bpy.ops.wm.save_as_mainfile(filepath=out)
'''


def test_a_simulated_groom_exports_and_renders_its_frame(installed, work, blender):
    """The frame a real Blender's export and render read is the simulated one, replayed from the
    start in a fresh process, roots where the animated curves put them."""
    here, inside = work
    with open(os.path.join(here, "sim_scene.py"), "w") as handle:
        handle.write(SIM_SCENE)
    exported = {}
    for state in ("on", "off"):
        _ok(blender("-b", "--python", f"{inside}/sim_scene.py", "--", f"{inside}/sim_{state}.blend", state))
        for frame in (1, 10):
            _ok(blender("-b", "-c", "hair_preview", "export", f"{inside}/sim_{state}.blend",
                        f"{inside}/sim_{state}_{frame}.hair", "--frame", frame))
            exported[state, frame] = hair_format.read(os.path.join(here, f"sim_{state}_{frame}.hair")).strands
    np.testing.assert_array_equal(exported["on", 1].points, exported["off", 1].points)   # the rest pose
    simulated, evaluated = exported["on", 10], exported["off", 10]
    roots = evaluated.offsets[:-1]
    np.testing.assert_array_equal(simulated.points[roots], evaluated.points[roots])
    assert np.abs(simulated.points - evaluated.points).max() > 0.1, "the strands lag and sag"
    _ok(blender("-b", "-c", "hair_preview", "render", f"{inside}/sim_on.blend", "--out", f"{inside}/sim.exr",
                "--width", 64, "--height", 48, "--lod", "raster", "--frame", 10))
    assert read_exr(os.path.join(here, "sim.exr"))["A"].max() > 0.0


CURVE_FORMS = '''
import importlib, json, sys
import bpy
import numpy as np
addon = "bl_ext.user_default.hair_preview.addon"
hair_export = importlib.import_module(addon + ".blender.hair_export")
resample_tree = importlib.import_module(addon + ".blender.evaluated_curves")._resample_tree
bpy.ops.wm.read_factory_settings(use_empty=True)
results = {}
forms = {"bezier": (2, {}), "nurbs_as_converted": (3, {}), "nurbs4": (3, {"nurbs_order": 4, "knots_mode": 0}),
         "nurbs3_endpoint": (3, {"nurbs_order": 3, "knots_mode": 1}),
         "nurbs5_endpoint_bezier": (3, {"nurbs_order": 5, "knots_mode": 3})}
for name, (kind, ints) in forms.items():
    curves = bpy.data.hair_curves.new(name)
    curves.add_curves([5, 7, 4])
    points = np.cumsum(np.random.default_rng(1).normal(scale=0.05, size=(16, 3)), axis=0).astype(np.float32)
    curves.attributes["position"].data.foreach_set("vector", points.ravel())
    obj = bpy.data.objects.new(name, curves)
    bpy.context.scene.collection.objects.link(obj)
    tree = bpy.data.node_groups.new("type", "GeometryNodeTree")       # Blender's own conversion
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    given, out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    spline = tree.nodes.new("GeometryNodeCurveSplineType")
    spline.spline_type = "BEZIER" if kind == 2 else "NURBS"
    tree.links.new(given.outputs[0], spline.inputs[0])
    tree.links.new(spline.outputs[0], out.inputs[0])
    obj.modifiers.new("type", "NODES").node_group = tree
    with bpy.context.temp_override(object=obj, active_object=obj):
        bpy.ops.object.modifier_apply(modifier="type")
    curves = obj.data
    for key, value in dict(ints, resolution=5).items():
        kind_of = "INT" if key == "resolution" else "INT8"
        attr = curves.attributes.get(key) or curves.attributes.new(key, kind_of, "CURVE")
        attr.data.foreach_set("value", [value] * 3)
    if kind == 2:
        tangent = np.gradient(points, axis=0) / 3.0
        for handle, sign in (("handle_left", -1.0), ("handle_right", 1.0)):
            attr = curves.attributes.get(handle) or curves.attributes.new(handle, "FLOAT_VECTOR", "POINT")
            attr.data.foreach_set("vector", (points + sign * tangent).ravel())
        for handle in ("handle_type_left", "handle_type_right"):
            curves.attributes[handle].data.foreach_set("value", [0] * 16)   # free: kept as written
    drawn = hair_export.object_strands(obj, bpy.context.evaluated_depsgraph_get(), drawn=True)
    obj.modifiers.new("eval", "NODES").node_group = resample_tree()
    data = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    theirs = np.empty(len(data.points) * 3, np.float32)
    data.attributes["position"].data.foreach_get("vector", theirs)
    theirs = theirs.reshape(-1, 3)
    error = float(np.abs(drawn.points - theirs).max()) if len(theirs) == drawn.point_count else None
    results[name] = {"ours": drawn.point_count, "blender": len(theirs), "error": error}
print("CURVE_FORMS " + json.dumps(results))
'''


def test_bezier_and_nurbs_are_drawn_at_blenders_evaluated_points(installed, work, blender, version):
    """The overlay's and headless frames' reading of Bézier and NURBS hair (made by Blender's
    Set Spline Type, which gives NURBS Bézier knots) matches the real Blender's own evaluation
    (4.3 counts NURBS resolution per point, 5.2 per knot span)."""
    here, inside = work
    with open(os.path.join(here, "curve_forms.py"), "w") as handle:
        handle.write(CURVE_FORMS)
    out = _ok(blender("-b", "--python", f"{inside}/curve_forms.py")).stdout
    results = json.loads(next(line for line in out.splitlines() if line.startswith("CURVE_FORMS "))[12:])
    for name, result in results.items():
        assert result["ours"] == result["blender"], (version, name, result)
        assert result["error"] < 2e-6, (version, name, result)
