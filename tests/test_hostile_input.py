"""Hostile-but-fair input: files that are not files, headers that lie about their
counts, values out of range, project files that reach outside their folder, .blend
files with scripts. Each gets the one-line error (or a documented warning)."""
import json
import os
import struct
import subprocess
import sys
import textwrap
import tracemalloc

import numpy as np
import pytest

from hair_preview.addon.jobs.frame_files import read_exr
from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.strands import HairError, StrandSet
from hair_preview.addon.render.settings import Settings
from hair_preview.addon.files import safe_input
from hair_preview.addon.formats import hair_format as hf
from hair_preview.addon.formats import tressfx
from helpers import one_error_line, random_strands, run_cli


def header(n_strands, n_points, bits=hf.BIT_POINTS, default_segments=0, thickness=1.0, transparency=0.0,
           color=(1.0, 1.0, 1.0)) -> bytes:
    return hf.HEADER.pack(hf.MAGIC, n_strands, n_points, bits, default_segments, thickness, transparency,
                          *color) + b"\0" * hf.INFO_SIZE


# --- item 4: inputs that hang or exhaust memory -------------------------------------------------

@pytest.mark.parametrize("kind", ["fifo", "folder", "device"])
def test_non_regular_inputs_are_refused_without_opening_them(tmp_path, kind):
    if kind == "fifo":
        path = tmp_path / "hair.hair"
        os.mkfifo(path)  # opening it for reading would block until a writer came
    elif kind == "folder":
        path = tmp_path / "folder.hair"
        path.mkdir()
    else:
        path = "/dev/zero"  # never ends
    for args in (["info", path], ["convert", path, tmp_path / "out.hair"]):
        res = run_cli(*args, timeout=60)
        one_error_line(res, f"{path}: is a", "not a regular file")
    assert not (tmp_path / "out.hair").exists()


def test_a_project_naming_a_fifo_is_refused(tmp_path):
    os.mkfifo(tmp_path / "guides.tfx")
    (tmp_path / "p.tfxproj").write_text("guides.tfx 2 0.4 5.0\n")
    one_error_line(run_cli("info", tmp_path / "p.tfxproj", timeout=60), "guides.tfx: is a FIFO")


def test_a_header_claiming_billions_of_points_is_refused_by_the_ceiling(tmp_path):
    path = tmp_path / "liar.hair"
    path.write_bytes(header(2 ** 32 - 1, 2 ** 32 - 1))  # 128 bytes, no segments array
    line = one_error_line(run_cli("info", path), path, "4,294,967,295 points", "limit of 200,000,000",
                          safe_input.MAX_POINTS_ENV)
    assert "raise it" in line


def test_header_counts_are_held_against_the_file_size_before_allocating(monkeypatch):
    """Under a raised ceiling the claim still meets the file's size: a 128-byte file that
    claims 50 million strands must be refused without the 400 MB segment table."""
    monkeypatch.setenv(safe_input.MAX_POINTS_ENV, str(10 ** 12))
    data = header(50_000_000, 50_000_000)
    tracemalloc.start()
    try:
        with pytest.raises(HairError, match="truncated: points array needs 600000000 bytes"):
            hf.decode(data, "liar.hair")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1 << 20, f"{peak} bytes allocated for a 128-byte file"


def test_ceiling_comes_from_the_environment(tmp_path):
    path = tmp_path / "good.hair"
    hf.write(str(path), random_strands(20, seed=1))
    env = dict(os.environ, **{safe_input.MAX_POINTS_ENV: "10"})
    res = subprocess.run([sys.executable, "-m", "hair_preview", "info", str(path)], capture_output=True,
                         text=True, env=env, cwd=os.path.dirname(os.path.dirname(__file__)), timeout=120)
    one_error_line(res, "limit of 10 ")
    env[safe_input.MAX_POINTS_ENV] = "lots"
    res = subprocess.run([sys.executable, "-m", "hair_preview", "info", str(path)], capture_output=True,
                         text=True, env=env, cwd=os.path.dirname(os.path.dirname(__file__)), timeout=120)
    one_error_line(res, f"error: {safe_input.MAX_POINTS_ENV}: must be a whole number")


def test_follow_hairs_and_demo_grooms_past_the_ceiling_are_refused_before_building(tmp_path, tressfx_dir):
    proj = os.path.join(tressfx_dir, "ponytail", "ponytail.tfxproj")
    res = run_cli("convert", proj, tmp_path / "p.hair", "--follow", 100000, timeout=60)
    one_error_line(res, proj, "100000 follow hairs per guide", "limit of 200,000,000")
    res = run_cli("demo-scene", tmp_path / "d.blend", "--strands", 100_000_000, timeout=60)
    one_error_line(res, "error: --strands:", "1,600,000,000 points")
    assert os.listdir(tmp_path) == []


# --- item 6: values out of range ----------------------------------------------------------------

@pytest.mark.parametrize("args, flag", [
    (["convert", "{proj}", "{tmp}/o.hair", "--seed", "-1"], "--seed"),
    (["demo-scene", "{tmp}/d.blend", "--seed", "-3"], "--seed"),
    (["demo-scene", "{tmp}/d.blend", "--points", "1"], "--points"),
    (["render", "{hair}", "--out", "{tmp}/f.exr", "--width", "9000"], "--width"),
    (["render", "{hair}", "--out", "{tmp}/f.exr", "--height", "-4"], "--height"),
    (["voxelize", "{hair}", "--res", "4096", "--out", "{tmp}/g.npz"], "--res"),
    (["convert", "{hair}", "{tmp}/o.hair", "--thickness", "nan"], "--thickness"),
    (["convert", "{hair}", "{tmp}/o.hair", "--thickness", "-0.1"], "--thickness"),
])
def test_arguments_out_of_range_name_their_flag(tmp_path, tressfx_dir, args, flag):
    hair = tmp_path.parent / f"{tmp_path.name}-in.hair"
    hf.write(str(hair), random_strands(5, seed=2))
    fill = dict(tmp=tmp_path, hair=hair, proj=os.path.join(tressfx_dir, "ponytail", "ponytail.tfxproj"))
    one_error_line(run_cli(*[a.format(**fill) for a in args]), f"error: {flag}: ")
    assert os.listdir(tmp_path) == []


def test_render_size_is_checked_against_the_gpu_limit():
    from types import SimpleNamespace

    from hair_preview.addon.jobs import render_job
    small_gpu = SimpleNamespace(max_texture_size=4096)
    render_job.check_size(4096, 100, small_gpu)
    with pytest.raises(HairError, match="5000 pixels is more than the 4096") as err:
        render_job.check_size(100, 5000, small_gpu)
    assert err.value.path == "--height"


@pytest.mark.parametrize("line, message", [
    ("guides.tfx 2 nan 5.0", "the follow radius must be finite"),
    ("guides.tfx 2 0.4 inf", "the tip separation factor must be finite"),
    ("guides.tfx -2 0.4 5.0", "follow hairs per guide must be 0 or more"),
    ("guides.tfx 2 -0.4 5.0", "the follow radius must be finite and >= 0"),
])
@pytest.mark.parametrize("verb", ["info", "render"])
def test_project_numbers_out_of_range_are_refused_with_their_line(tmp_path, tressfx_dir, line, message, verb):
    import shutil
    shutil.copy(os.path.join(tressfx_dir, "ponytail", "tail.tfx"), tmp_path / "guides.tfx")
    proj = tmp_path / "p.tfxproj"
    proj.write_text("# a project\n" + line + "\n")
    args = [verb, proj] + (["--out", tmp_path / "f.exr"] if verb == "render" else [])
    res = run_cli(*args)
    assert res.stdout == "", "info printed something that is not JSON"
    one_error_line(res, f"{proj}: line 2: {message}")


def test_info_output_is_strict_json(tressfx_dir):
    res = run_cli("info", os.path.join(tressfx_dir, "ponytail", "ponytail.tfxproj"))
    assert res.returncode == 0, res.stderr

    def no_constants(name):
        raise AssertionError(f"{name} in info output")
    info = json.loads(res.stdout, parse_constant=no_constants)
    assert info["strands"] == 4714 * 5 and np.isfinite(info["bbox_min"]).all()


def test_empty_hair_converts_and_an_empty_curves_object_exports(tmp_path):
    empty = tmp_path / "empty.hair"
    empty.write_bytes(header(0, 0))
    res = run_cli("convert", empty, tmp_path / "again.hair")
    assert res.returncode == 0 and res.stderr == "", res.stderr
    info = json.loads(run_cli("info", tmp_path / "again.hair").stdout)
    assert (info["strands"], info["points"]) == (0, 0)
    script = textwrap.dedent(f"""
        import bpy
        bpy.ops.wm.read_factory_settings(use_empty=True)
        hair = bpy.data.objects.new("Hair", bpy.data.hair_curves.new("Hair"))
        bpy.context.scene.collection.objects.link(hair)
        bpy.ops.wm.save_as_mainfile(filepath={str(tmp_path / "empty.blend")!r})
    """)
    subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, timeout=120)
    res = run_cli("export", tmp_path / "empty.blend", tmp_path / "curves.hair", "--object", "Hair")
    assert res.returncode == 0, res.stderr
    info = json.loads(run_cli("info", tmp_path / "curves.hair").stdout)
    assert (info["strands"], info["points"]) == (0, 0)


def _hair_with(tmp_path, name, **arrays):
    s = random_strands(30, seed=4)
    for key, value in arrays.items():
        setattr(s, key, np.asarray(value(s.point_count), np.float32))
    path = tmp_path / name
    path.write_bytes(hf.encode(s, extended=False))
    return path, s


def test_negative_thickness_is_refused(tmp_path):
    path, s = _hair_with(tmp_path, "neg.hair", thickness=lambda n: np.where(np.arange(n) == 7, -1e-4, 1e-4))
    one_error_line(run_cli("render", path, "--out", tmp_path / "f.exr"), path, "thickness of point 7 (strand",
                   "a diameter cannot be negative")
    assert not (tmp_path / "f.exr").exists()


def test_transparency_and_colour_out_of_range_are_clamped_with_a_warning(tmp_path):
    path, s = _hair_with(tmp_path, "wild.hair", transparency=lambda n: np.linspace(-0.5, 1.5, n),
                         color=lambda n: np.tile([-0.2, 0.5, 3.0], (n, 1)))
    out = tmp_path / "out.hair"
    res = run_cli("convert", path, out)
    assert res.returncode == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith(f"warning: {path}: ") for line in lines), res.stderr
    assert "transparency outside [0, 1]" in lines[0] and "clamped to [0, 1]" in lines[0]
    assert "negative colour" in lines[1] and "clamped to 0" in lines[1]
    back = hf.read(str(out)).strands
    assert back.transparency.min() == 0.0 and back.transparency.max() == 1.0
    assert back.color.min() == 0.0 and back.color[:, 2].max() == pytest.approx(3.0), "HDR colour is kept"


def test_fully_transparent_hair_renders_with_a_warning_not_silently(tmp_path):
    path, _ = _hair_with(tmp_path, "ghost.hair", transparency=lambda n: np.ones(n))
    exr = tmp_path / "f.exr"
    res = run_cli("render", path, "--out", exr, "--width", 48, "--height", 32)
    assert res.returncode == 0, res.stderr
    assert res.stderr.strip().splitlines() == [f"warning: {exr}: the frame shows no hair: it is outside the "
                                               f"camera's view or fully transparent"]
    assert read_exr(str(exr))["A"].max() == 0.0


@pytest.mark.parametrize("scale, offset, renders", [
    (1e-30, 0.0, False), (1e-7, 0.0, False), (1e-4, 0.0, True), (1e9, 0.0, True), (1e30, 0.0, False),
    (1.0, 1e6, False)])
def test_extreme_coordinates_render_or_are_refused(tmp_path, scale, offset, renders):
    g = scalp_groom(400, 6, "wavy", seed=3)
    s = StrandSet(points=g.points.astype(np.float64) * scale + offset, offsets=g.offsets,
                  thickness=g.thickness * np.float32(scale) if scale > 1e-30 else None)
    path = tmp_path / "scaled.hair"
    path.write_bytes(hf.encode(s))
    exr = tmp_path / "f.exr"
    res = run_cli("render", path, "--out", exr, "--width", 64, "--height", 48)
    if renders:
        assert res.returncode == 0, res.stderr
        assert (read_exr(str(exr))["A"] > 0.3).sum() > 20, "the view did not fit the hair"
    else:
        one_error_line(res, path, "move it toward the origin" if offset else "units across")
        assert not exr.exists()


@pytest.mark.parametrize("scale, ok", [(1e-38, False), (1e30, True)])
def test_voxelize_never_loses_points_silently(tmp_path, scale, ok):
    g = scalp_groom(300, 6, "wavy", seed=3)
    path = tmp_path / "scaled.hair"
    path.write_bytes(hf.encode(StrandSet(points=g.points.astype(np.float64) * scale, offsets=g.offsets)))
    res = run_cli("voxelize", path, "--res", 32, "--method", "vertex", "--out", tmp_path / "g.npz")
    if ok:
        assert res.returncode == 0, res.stderr
        density = np.load(tmp_path / "g.npz")["density"]
        assert density.sum() == g.point_count, "a vertex grid counts every point once"
    else:
        one_error_line(res, path, "float32")
        assert not (tmp_path / "g.npz").exists()


def test_points_lost_counts_points_the_grid_left_empty():
    from types import SimpleNamespace

    from hair_preview.addon.jobs.voxel_job import points_lost
    s = StrandSet.from_counts([[0.1, 0.1, 0.1], [0.9, 0.9, 0.9], [0.5, 0.5, 0.5], [0.1, 0.1, 0.9]], 2)
    density = np.zeros((2, 2, 2), np.uint32)
    grid = SimpleNamespace(density=density, origin=np.zeros(3, np.float32), voxel_size=np.full(3, 0.5, np.float32))
    assert points_lost(s, grid) == 4
    density[0, 0, 0] = density[1, 1, 1] = 1
    assert points_lost(s, grid) == 1  # only (0.1, 0.1, 0.9), in voxel (0, 0, 1)


# --- item 8: what a file means elsewhere --------------------------------------------------------

def test_header_default_thickness_is_the_previews_diameter(tmp_path, tressfx_dir):
    bare = random_strands(10, seed=3, attributes=False)
    _, _, _, bits, _, thick, *_ = hf.HEADER.unpack_from(hf.encode(bare))
    assert not bits & hf.BIT_THICKNESS and thick == pytest.approx(Settings().default_thickness)
    out = tmp_path / "mohawk.hair"
    assert run_cli("convert", os.path.join(tressfx_dir, "ratboy", "Ratboy_mohawk.tfx"), out).returncode == 0
    _, _, _, bits, _, thick, *_ = hf.HEADER.unpack_from(out.read_bytes())
    assert not bits & hf.BIT_THICKNESS and thick == pytest.approx(0.02), "TressFX is in centimetres"
    res = run_cli("convert", os.path.join(tressfx_dir, "ratboy", "Ratboy_mohawk.tfx"), out, "--thickness", 0.05)
    assert res.returncode == 0, res.stderr
    _, _, _, bits, _, thick, *_ = hf.HEADER.unpack_from(out.read_bytes())
    assert not bits & hf.BIT_THICKNESS and thick == pytest.approx(0.05)


def test_export_thickness_overrides_the_curves_radius(tmp_path):
    blend, out = tmp_path / "demo.blend", tmp_path / "demo.hair"
    assert run_cli("demo-scene", blend, "--strands", 50, "--points", 4).returncode == 0
    res = run_cli("export", blend, out, "--thickness", 0.001)
    assert res.returncode == 0, res.stderr
    back = hf.read(str(out))
    assert "thickness" not in back.arrays and np.allclose(back.strands.thickness, 0.001)


@pytest.mark.parametrize("flag", [["--follow", "2"], ["--seed", "3"], ["--allow-outside"]])
@pytest.mark.parametrize("kind", ["hair", "tfx"])
def test_project_flags_on_other_inputs_are_errors(tmp_path, tressfx_dir, flag, kind):
    src = tmp_path / "in.hair"
    hf.write(str(src), random_strands(5, seed=2))
    if kind == "tfx":
        src = os.path.join(tressfx_dir, "ratboy", "Ratboy_mohawk.tfx")
    one_error_line(run_cli("convert", src, tmp_path / "out.hair", *flag), f"error: {flag[0]}: ",
                   "applies to a .tfxproj input only")
    assert not (tmp_path / "out.hair").exists()


@pytest.mark.parametrize("name", ["../outside/guides.tfx", "ABSOLUTE", "sub\\..\\..\\guides.tfx"])
def test_a_project_reaching_outside_its_folder_needs_allow_outside(tmp_path, tressfx_dir, name):
    import shutil
    (tmp_path / "outside").mkdir()
    (tmp_path / "project").mkdir()
    shutil.copy(os.path.join(tressfx_dir, "ponytail", "tail.tfx"), tmp_path / "outside" / "guides.tfx")
    if name == "ABSOLUTE":
        name = str(tmp_path / "outside" / "guides.tfx")
    proj = tmp_path / "project" / "p.tfxproj"
    proj.write_text(f"{name} 1 0.4 5.0\n")
    one_error_line(run_cli("info", proj), f"{proj}: line 1: {name!r} is outside the project's folder",
                   "--allow-outside")
    if "\\" in name:
        return  # a Windows path means nothing on this system: refused, and there is nothing to read
    res = run_cli("info", proj, "--allow-outside")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["strands"] == 255 * 2
    assert tressfx.inside_folder("guides/tail.tfx") and not tressfx.inside_folder("a/../../b.tfx")


def test_opening_a_blend_never_runs_its_scripts(tmp_path):
    """The .blend's registered text block writes a marker when it runs. With auto-run on, a
    plain open runs it (the control); the CLI's export and render of the same file do not."""
    blend, marker = tmp_path / "scripted.blend", tmp_path / "ran.txt"
    make = textwrap.dedent(f"""
        import bpy
        from hair_preview.addon.blender.scene_builder import build_demo_scene
        build_demo_scene(20, 4)
        text = bpy.data.texts.new("autorun.py")
        text.write("open({str(marker)!r}, 'w').write('ran')\\n")
        text.use_module = True
        bpy.ops.wm.save_as_mainfile(filepath={str(blend)!r})
    """)
    subprocess.run([sys.executable, "-c", make], check=True, capture_output=True, timeout=120)
    run = textwrap.dedent(f"""
        import os, sys, bpy
        bpy.context.preferences.filepaths.use_scripts_auto_execute = True
        if sys.argv[1] == "control":
            bpy.ops.wm.open_mainfile(filepath={str(blend)!r})
            sys.exit(0)
        from hair_preview.addon.cli import main
        sys.exit(main(sys.argv[1:]))
    """)
    for args in (["export", str(blend), str(tmp_path / "x.hair")],
                 ["render", str(blend), "--out", str(tmp_path / "x.exr"), "--width", "32", "--height", "24"]):
        res = subprocess.run([sys.executable, "-c", run, *args], capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr
        assert not marker.exists(), f"{args[0]} ran the .blend's script"
    subprocess.run([sys.executable, "-c", run, "control"], check=True, capture_output=True, timeout=120)
    assert marker.read_text() == "ran", "control: with auto-run on, the script runs on a plain open"


def test_regular_file_reports_what_the_path_is(tmp_path):
    with pytest.raises(HairError, match="no such file"):
        safe_input.regular_file(str(tmp_path / "missing"))
    (tmp_path / "f").write_bytes(b"x")
    with pytest.raises(HairError, match="a folder in the path is a file"):
        safe_input.regular_file(str(tmp_path / "f" / "x"))
    assert safe_input.regular_file(str(tmp_path / "f")) == 1
