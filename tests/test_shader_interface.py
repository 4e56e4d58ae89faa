"""One source for every number Python and GLSL share: Python defines it and every program is
built with it as a #define; the shaders hold no copy and no fallback value (a program built
without a define it uses fails, naming it); an unknown uniform name raises; block layouts
(the voxel list's header) come from one description."""
import ast
import importlib
import itertools
import pathlib
import re

import numpy as np
import pytest

from hair_preview.addon.gpu import dispatch, shader_source
from hair_preview.addon.gpu.gl_context import TIER_33, TIER_43
from hair_preview.addon.gpu.programs import ProgramCache
from hair_preview.addon.gpu.shader_interface import BlockLayout, Member, ShaderInterfaceError, glsl_literal
from hair_preview.addon.gpu.uniforms import UniformError, set_uniforms
from hair_preview.addon.render import shader_interface as render_interface
from hair_preview.addon.render.shader_interface import render_defines
from hair_preview.addon.render.settings import DEFERRED_NODE_BYTES, NODE_BYTES
from hair_preview.addon.sim import gpu as sim_gpu
from hair_preview.addon.sim.gpu import sim_defines
from helpers import REPO

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)

ROOT = shader_source.SHADER_ROOT
ADDON = pathlib.Path(REPO) / "addon"
COMMENTS = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)
# The defines a pass adds to the interface's (each with a value it may take).
PASS_DEFINES = {"HP_PCF_RADIUS": 2, "HP_SHORTCUT_LAYERS": 4, "HP_SORTED_FRAGMENTS": 8, "HP_DEFERRED_OBJECTS": 16}
SIM_FLAGS = {"HP_SIM_STRAND_LANES": 16, "HP_SIM_WIND": 1, "HP_SIM_GLOBAL": 1, "HP_SIM_LOCAL": 1,
             "HP_SIM_LOCAL_ITERATIONS": 2, "HP_SIM_LENGTH_ITERATIONS": 2, "HP_SIM_INEXTENSIBLE": 0, "HP_SIM_COLLIDE": 1}
VARIANTS = ({}, {"HP_AO": 1, "HP_LOD_DITHER": 1, "HP_DEFERRED": 1, "HP_HOST_DEPTH": 1, "HP_HOST_DISPLAY": 1},
            {"HP_COUNT_ONLY": 1, "HP_VOLUME_TANGENTS": 1, "HP_PACKED_POINTS": 1, "HP_VOLUME_POINT_TANGENTS": 1})


def shader_files():
    return sorted(p for p in ROOT.rglob("*") if p.suffix in (".glsl", ".vert", ".frag", ".comp"))


def stages():
    return [p for p in shader_files() if p.suffix != ".glsl"]


def code(path) -> str:
    return COMMENTS.sub("", path.read_text())


def interface_defines(rel: str, tier: int = 43) -> dict:
    """What ProgramCache and the pass give a stage (as tests/test_render_* build it)."""
    base = {"HP_TIER": tier, "HP_MAX_GROUPS_X": dispatch.MAX_GROUPS_X}
    if rel.startswith("sim/"):
        return {**base, **sim_defines(), **SIM_FLAGS}
    return {**base, **render_defines(), **PASS_DEFINES}


def python_define_names() -> set:
    """Every HP_* name the Python side hands to GLSL: the interfaces' defines and every HP_*
    string literal in addon/ (the passes' own defines and variant flags)."""
    names = set(render_defines()) | set(sim_defines()) | {"HP_TIER", "HP_MAX_GROUPS_X"}
    for path in ADDON.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and \
                    re.fullmatch(r"HP_[A-Z0-9_]+", node.value):
                names.add(node.value)
    return names


# -- no copies in GLSL ----------------------------------------------------------------------------
def switches() -> set:
    """HP_* names the shaders only test with #ifdef / #ifndef / defined() (variant switches: a
    stage may switch one on for itself, as tangent_resolve.comp does HP_VOLUME_TANGENTS)."""
    valued = set()
    for path in shader_files():
        for line in code(path).splitlines():
            text = re.sub(r"^\s*#\s*(ifdef|ifndef|define|undef)\s+\w+", "", line)
            text = re.sub(r"defined\s*\(?\s*\w+\s*\)?", "", text)
            valued.update(re.findall(r"\bHP_[A-Z0-9_]+", text))
    return python_define_names() - valued


def test_the_shaders_define_no_name_python_defines():
    names = python_define_names() - switches()
    assert "HP_VOLUME_TANGENTS" not in names and "HP_AO" not in names
    assert {"HP_SORTED_FRAGMENTS", "HP_PCF_RADIUS", "HP_SHORTCUT_LAYERS", "HP_NODE_WORDS", "HP_LIST_END",
            "HP_GROUP_VOLUME", "HP_SIM_ITEM_GROUP", "HP_SIM_SUBSTEP_VEC4S", "HP_LIGHT_SPOT", "HP_FILTER_MEAN",
            "HP_DEFERRED_NODE_WORDS", "HP_VOXEL_LIST_HEADER", "HP_MAX_GROUPS_X"} <= names
    found = []
    for path in shader_files():
        for m in re.finditer(r"^\s*#\s*define\s+(\w+)", code(path), re.M):
            if m.group(1) in names:
                found.append(f"{path.relative_to(ROOT)}: #define {m.group(1)}")
    assert not found, "a Python define copied into GLSL (or a fallback for it): " + "; ".join(found)


def test_no_fallback_defaults_for_missing_defines():
    """``#ifndef X / #define X value`` (a default when the host forgot X) is gone; what is left
    of that shape are include guards (no value) and #error checks."""
    found = []
    for path in shader_files():
        for m in re.finditer(r"#\s*ifndef\s+(\w+)\s*\n\s*#\s*define\s+(\w+)[ \t]+(\S.*)", code(path)):
            if m.group(1) == m.group(2):
                found.append(f"{path.relative_to(ROOT)}: {m.group(1)} defaults to {m.group(3).strip()}")
    assert not found


LITERAL_PATTERNS = {
    # compute group sizes: the kernels' local size and the counts derived from it
    "a local size literal (use HP_GROUP_* / HP_SIM_*_GROUP)": r"local_size_[xyz]\s*=\s*(?!1\b)\d",
    "a linear invocation of a literal group size": r"(linear_invocation|invocation_segments)\s*\(\s*\d",
    "a sim group index times a literal": r"sim_group_index\s*\(\s*\)\s*\*\s*\d",
    "the dispatch row limit (HP_MAX_GROUPS_X)": r"\b65535u?\b",
    "a group count rounded with literals": r"\+\s*63u?\s*\)\s*/\s*64",
    # record sizes and markers
    "a literal record size (SUBSTEP_VEC4S, MOTION_VEC4S, NODE_WORDS)": r"(VEC4S|NODE_WORDS)\s*=\s*\d",
    "the list end marker (HP_LIST_END)": r"HP_LIST_END\s+0x",
    # codes
    "a light kind literal (HP_LIGHT_*)": r"\bkind\s*[!=]=\s*\d",
    "a filter mode literal (HP_FILTER_*)": r"hp_filter_mode\s*[!=]=\s*\d",
    "a literal voxel list header (HP_VOXEL_LIST_HEADER)": r"uint\s+hp_list_(groups|count)\b",
}


@pytest.mark.parametrize("what", sorted(LITERAL_PATTERNS))
def test_no_literal_where_python_defines_the_number(what):
    pattern = re.compile(LITERAL_PATTERNS[what])
    found = [f"{path.relative_to(ROOT)}:{code(path)[:m.start()].count(chr(10)) + 1}"
             for path in shader_files() for m in pattern.finditer(code(path))]
    assert not found, f"{what}: {found}"


def test_python_sizes_follow_the_interface():
    assert NODE_BYTES == 4 * render_interface.NODE_WORDS
    assert DEFERRED_NODE_BYTES == 4 * render_interface.DEFERRED_NODE_WORDS
    header = render_interface.VOXEL_LIST_HEADER
    assert (header.offsets, header.size) == ({"hp_list_groups": 0, "hp_list_count": 12}, 16)
    assert header.glsl_members() == "uint hp_list_groups[3]; uint hp_list_count;"
    voxelize = importlib.import_module("hair_preview.addon.render.volume.voxelize")
    assert (voxelize.LIST_HEADER_BYTES, voxelize.LIST_COUNT_OFFSET) == (16, 12)
    assert voxelize.FILTER_MODES is render_interface.FILTER_MODES
    from hair_preview.addon.render import lights
    assert lights.LIGHT_KINDS is render_interface.LIGHT_KINDS
    d = render_defines()
    assert (d["HP_LIGHT_SUN"], d["HP_LIGHT_POINT"], d["HP_LIGHT_SPOT"]) == (0, 1, 2)
    assert d["HP_LIST_END"] == render_interface.LIST_END == 0xFFFFFFFF
    s = sim_defines()
    assert (s["HP_SIM_SUBSTEP_VEC4S"], s["HP_SIM_MOTION_VEC4S"], s["HP_SIM_ITEM_GROUP"]) == \
        (sim_gpu.SUBSTEP_VEC4S, sim_gpu.MOTION_VEC4S, sim_gpu.ITEM_GROUP)


# -- a missing define is an error naming it -------------------------------------------------------
@pytest.mark.parametrize("path", stages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_stage_has_every_define_it_uses(path):
    rel = str(path.relative_to(ROOT))
    for flags, tier in itertools.product(VARIANTS, (43, 33)):
        shader_source.build(rel, tier * 10, {**interface_defines(rel, tier), **flags, "HP_TIER": tier})


@pytest.mark.parametrize("rel, name", [
    ("linked_lists/fragment_list_resolve.frag", "HP_SORTED_FRAGMENTS"),   # was a fallback of 8
    ("linked_lists/deferred_resolve.frag", "HP_SORTED_FRAGMENTS"),
    ("shortcut/resolve.frag", "HP_SHORTCUT_LAYERS"),                      # was 4
    ("raster/strand_opaque.frag", "HP_PCF_RADIUS"),                       # was 2
    ("volume/clear.comp", "HP_GROUP_VOLUME"),                              # a local size
    ("volume/filter.comp", "HP_FILTER_MEAN"),
    ("linked_lists/fragment_list_clear.comp", "HP_NODE_WORDS"),           # read by an #if
    ("sim/step_strands.comp", "HP_SIM_WIND"),                             # an #if flag
    ("sim/head_motion.comp", "HP_SIM_SUBSTEP_VEC4S"),
])
def test_a_stage_built_without_a_define_it_uses_fails_naming_it(rel, name):
    defines = {**interface_defines(rel), "HP_DEFERRED": 1}
    del defines[name]
    with pytest.raises(shader_source.ShaderSourceError, match=name) as err:
        shader_source.build(rel, 430, defines)
    assert "used at" in str(err.value)


def test_the_check_follows_the_branches_and_macros(tmp_path):
    (tmp_path / "a.frag").write_text(
        "#define HP_TWICE (2 * HP_BASE)\n"
        "#ifdef HP_FLAG\nint f = HP_ONLY_WITH_FLAG;\n#else\nint g = 1;\n#endif\n"
        "#if HP_LEVEL >= 2 && !defined(HP_OFF)\nint h = HP_TWICE;\n#endif\n"
        "const float HP_LOCAL = 1.0;\nfloat k = HP_LOCAL; // HP_IN_A_COMMENT\n")
    build = lambda d: shader_source.build("a.frag", 430, d, root=tmp_path)  # noqa: E731
    build({"HP_LEVEL": 1})                                        # nothing else is needed then
    with pytest.raises(shader_source.ShaderSourceError, match="HP_ONLY_WITH_FLAG"):
        build({"HP_LEVEL": 1, "HP_FLAG": 1})
    with pytest.raises(shader_source.ShaderSourceError, match=r"HP_BASE \(used at a.frag:8\)"):
        build({"HP_LEVEL": 2})                                    # through HP_TWICE
    build({"HP_LEVEL": 2, "HP_OFF": 1})
    with pytest.raises(shader_source.ShaderSourceError, match="HP_LEVEL"):
        build({})                                                 # Mesa would take it as 0
    assert "HP_LEVEL" in build({"HP_LEVEL": 2, "HP_BASE": 1}).splitlines()[1]


def test_a_program_built_without_a_define_fails_to_compile_naming_it(gpu):
    """Through the program cache, as a pass builds it (the compiler itself would say
    "compile-time constant expressions require GLSL 4.40" for a missing local size)."""
    defines = render_defines()
    del defines["HP_GROUP_VOLUME"]
    with pytest.raises(shader_source.ShaderSourceError, match="HP_GROUP_VOLUME"):
        gpu.programs.compute("volume/clear.comp", TIER_43, {**defines, "HP_VOLUME_ACCUMULATE": 1})
    with pytest.raises(shader_source.ShaderSourceError, match="HP_SORTED_FRAGMENTS"):
        gpu.programs.program("common/fullscreen.vert", "linked_lists/fragment_list_resolve.frag", gpu.tier,
                             render_defines())


# -- uniforms ----------------------------------------------------------------------------------------
def test_an_unknown_uniform_name_raises_and_a_dropped_one_is_skipped(gpu):
    program = gpu.programs.program("common/fullscreen.vert", "linked_lists/fragment_list_resolve.frag", gpu.tier,
                                   render_defines({"HP_SORTED_FRAGMENTS": 4}))
    assert "hp_background_depth" in program.extra.declared_uniforms
    set_uniforms(program, {"hp_background_depth": 5.0, "hp_node_capacity": 7})
    assert program["hp_background_depth"].value == 5.0
    with pytest.raises(UniformError, match="'hp_backgrond_depth'") as err:
        set_uniforms(program, {"hp_backgrond_depth": 5.0})
    assert "fragment_list_resolve.frag" in str(err.value) and "hp_background_depth" in str(err.value)
    with pytest.raises(UniformError, match="hp_inv_view_projection"):   # declared by the HP_AO variant only
        set_uniforms(program, {"hp_inv_view_projection": bytes(64)})
    ao = gpu.programs.program("common/fullscreen.vert", "linked_lists/fragment_list_resolve.frag", gpu.tier,
                              render_defines({"HP_SORTED_FRAGMENTS": 4, "HP_AO": 1}))
    set_uniforms(ao, {"hp_inv_view_projection": bytes(64)})
    # a program made outside the cache knows only what the driver kept
    plain = gpu.ctx.program(vertex_shader="#version 330\nvoid main() { gl_Position = vec4(0.0); }",
                            fragment_shader="#version 330\nuniform float u_dropped;\nout vec4 o;\n"
                                            "void main() { o = vec4(1.0); }")
    with pytest.raises(UniformError, match="u_dropped"):
        set_uniforms(plain, {"u_dropped": 1.0})


def test_declared_uniforms_are_read_from_the_active_code():
    stage = shader_source.build_stage("linked_lists/fragment_list_resolve.frag", 430,
                                      {**interface_defines("linked_lists/fragment_list_resolve.frag")})
    assert {"hp_background_depth", "hp_node_capacity", "hp_fragment_heads"} <= stage.uniforms
    assert "hp_inv_view_projection" not in stage.uniforms and "hp_ao_density" not in stage.uniforms
    with_ao = shader_source.build_stage("linked_lists/fragment_list_resolve.frag", 430,
                                        {**interface_defines("linked_lists/fragment_list_resolve.frag"), "HP_AO": 1})
    assert {"hp_inv_view_projection", "hp_ao_density"} <= with_ao.uniforms


# -- the machinery ------------------------------------------------------------------------------------
def test_glsl_literals():
    assert [glsl_literal(v) for v in (True, 3, -2, 0xFFFFFFFF, 1024.0, 1e10, 0.25, "a b")] == \
        ["1", "3", "-2", "0xFFFFFFFFu", "1024.0", "10000000000.0", "0.25", "a b"]
    for bad in (float("nan"), 1 << 40, "two\nlines", None):
        with pytest.raises(ShaderInterfaceError):
            glsl_literal(bad)
    with pytest.raises(shader_source.ShaderSourceError, match="bad define name"):
        shader_source.build("common/fullscreen.vert", 430, {"HP X": 1})


def test_block_layouts_follow_std140_and_std430():
    members = [Member("a", "vec3"), Member("b", "float"), Member("c", "float", 3), Member("m", "mat4"),
               Member("v", "vec2"), Member("u", "uvec4", 2)]
    std140, std430 = BlockLayout(members, "std140"), BlockLayout(members, "std430")
    assert std140.offsets == {"a": 0, "b": 12, "c": 16, "m": 64, "v": 128, "u": 144}
    assert std430.offsets == {"a": 0, "b": 12, "c": 16, "m": 32, "v": 96, "u": 112}
    assert (std140.size, std430.size) == (176, 144)
    values = {"a": (1, 2, 3), "b": 4, "c": (5, 6, 7), "m": np.arange(16), "v": (8, 9), "u": np.arange(8)}
    data = np.frombuffer(std140.pack(values), np.float32)
    assert list(data[:5]) == [1, 2, 3, 4, 5] and data[8] == 6 and data[12] == 7
    assert list(data[16:32]) == list(range(16))
    with pytest.raises(ShaderInterfaceError, match=r"unknown \['d'\], missing \['b'\]"):
        std140.pack({**{k: v for k, v in values.items() if k != "b"}, "d": 1})
    with pytest.raises(ShaderInterfaceError, match="takes 3 numbers"):
        std140.pack({**values, "c": (1, 2)})


def test_dispatch_groups_are_one_helper():
    assert dispatch.dispatch_groups(0, 64) == (1, 1, 1)
    assert dispatch.dispatch_groups(129, 64) == (3, 1, 1)
    assert dispatch.dispatch_groups(dispatch.MAX_GROUPS_X * 64 + 1, 64) == (dispatch.MAX_GROUPS_X, 2, 1)
    assert dispatch.grid_groups((17, 8), 8) == (3, 1, 1)
    assert dispatch.grid_groups((5, 5, 5), 4) == (2, 2, 2)
    voxelize = importlib.import_module("hair_preview.addon.render.volume.voxelize")
    assert not hasattr(voxelize, "MAX_GROUPS_X") and not hasattr(sim_gpu, "MAX_GROUPS_X")
    assert voxelize.dispatch_groups is sim_gpu.dispatch_groups is dispatch.dispatch_groups


def test_tier_33_programs_get_the_same_interface(gpu):
    """A 3.3-tier program (vertex pulling from textures) builds with the same defines."""
    program = gpu.programs.program("raster/strand_quad.vert", "raster/strand_opaque.frag", TIER_33,
                                   render_defines({"HP_PCF_RADIUS": 1}))
    assert render_interface.CAMERA_BLOCK_NAME in program.extra.declared_uniforms
    cache = ProgramCache(gpu.ctx)
    assert cache.program("raster/strand_quad.vert", "raster/strand_opaque.frag", TIER_33,
                         render_defines({"HP_PCF_RADIUS": 1})) is not program
    cache.release()


# -- the frame's shading block ------------------------------------------------------------------------
def test_the_shading_block_is_declared_once_from_its_description():
    """raster/frame_shading.glsl declares the block from HP_SHADING_BLOCK; no strand shader
    declares one of its members as a plain uniform."""
    members = {m.name for m in render_interface.SHADING_BLOCK.members}
    assert {"hp_light_position", "hp_light_shadow_matrix", "hp_ambient", "hp_pcf_stride"} <= members
    declared = []
    for path in shader_files():
        if path.relative_to(ROOT).parts[0] == "volume":      # the raymarch has its own (not this block)
            continue
        for m in re.finditer(r"\buniform\s+\w+\s+(\w+)", code(path)):
            if m.group(1) in members:
                declared.append(f"{path.relative_to(ROOT)}: {m.group(1)}")
    assert not declared
    text = code(ROOT / "raster" / "frame_shading.glsl")
    assert re.search(r"uniform\s+" + render_interface.SHADING_BLOCK_NAME + r"\s*\{\s*HP_SHADING_BLOCK\s*\}", text)
    layout = render_interface.SHADING_BLOCK
    assert layout.rule == "std140" and layout.offsets["hp_light_shadow_matrix"] % 16 == 0
    # 3 vec4[4] + 2 mat4[4] + vec4[4] = 768 bytes; then the vec3 (12) with a float beside it, 6 more floats
    assert (layout.offsets["hp_ambient"], layout.offsets["hp_kk_diffuse"], layout.offsets["hp_shadow_epsilon"]) == \
        (768, 780, 804)
    assert layout.size == 816


def test_the_shading_block_holds_what_the_program_reads(gpu):
    """The block bytes land where the compiler puts the members (its std140 offsets), and its
    members are no plain uniforms to set."""
    program = gpu.programs.program("raster/strand_quad.vert", "raster/strand_opaque.frag", gpu.tier,
                                   render_defines({"HP_PCF_RADIUS": 2}))
    block = program[render_interface.SHADING_BLOCK_NAME]
    layout = render_interface.SHADING_BLOCK
    assert layout.offsets["hp_shadow_epsilon"] + 4 <= block.size <= layout.size    # the driver's std140 size
    with pytest.raises(UniformError, match="hp_ambient"):
        set_uniforms(program, {"hp_ambient": (1.0, 1.0, 1.0)})
    from hair_preview.addon.gpu.uniforms import UniformBlock
    ubo = UniformBlock(gpu.ctx, render_interface.SHADING_BLOCK_NAME, render_interface.SHADING_BLOCK,
                       render_interface.UBO["SHADING"])
    try:
        with pytest.raises(ShaderInterfaceError, match="missing"):
            ubo.write({"hp_ambient": (1.0, 1.0, 1.0)})
        assert_binds_where_declared(gpu, ubo, program, block, render_interface.UBO["SHADING"])
    finally:
        ubo.release()


def assert_binds_where_declared(gpu, ubo, program, block, binding):
    """``ubo`` binds on ``binding`` in a program that declares it; the LoD composite, which
    declares no block, refuses it."""
    ubo.bind(program)
    assert block.binding == binding
    composite = gpu.programs.program("common/fullscreen.vert", "lod/depth_sorted_over.frag", gpu.tier,
                                    render_defines())
    with pytest.raises(UniformError, match="no such block"):
        ubo.bind(composite)


# -- the frame's camera block -------------------------------------------------------------------------
def test_the_camera_block_is_declared_once_from_its_description():
    """common/frame_camera.glsl declares the block from HP_CAMERA_BLOCK; no shader declares one
    of its members as a plain uniform (the raymarch's vertex and fragment stages included)."""
    members = {m.name for m in render_interface.CAMERA_BLOCK.members}
    assert {"hp_view", "hp_projection", "hp_eye", "hp_eye_forward", "hp_orthographic", "hp_near",
            "hp_viewport"} == members
    declared = [f"{path.relative_to(ROOT)}: {m.group(1)}" for path in shader_files()
                for m in re.finditer(r"\buniform\s+\w+\s+(\w+)", code(path)) if m.group(1) in members]
    assert not declared
    text = code(ROOT / "common" / "frame_camera.glsl")
    assert re.search(r"uniform\s+" + render_interface.CAMERA_BLOCK_NAME + r"\s*\{\s*HP_CAMERA_BLOCK\s*\}", text)
    layout = render_interface.CAMERA_BLOCK
    assert layout.rule == "std140" and render_interface.UBO["CAMERA"] != render_interface.UBO["SHADING"]
    # 2 mat4 = 128 bytes; each vec3 (12) with a scalar beside it; the vec2 on its own 8
    assert [layout.offsets[m.name] for m in layout.members] == [0, 64, 128, 140, 144, 156, 160]
    assert layout.size == 176


def test_the_camera_block_holds_what_the_program_reads(gpu):
    """The driver's block is as large as the described one, its members are no plain uniforms
    to set, and the block binds on UBO["CAMERA"] (a program without a camera refuses it)."""
    from hair_preview.addon.gpu.uniforms import UniformBlock
    from hair_preview.addon.render.passes.frame_camera import camera_values
    from hair_preview.addon.render.view import View
    program = gpu.programs.program("volume/raymarch.vert", "volume/raymarch.frag", gpu.tier, render_defines())
    block = program[render_interface.CAMERA_BLOCK_NAME]
    layout = render_interface.CAMERA_BLOCK
    assert layout.offsets["hp_viewport"] + 8 <= block.size <= layout.size
    with pytest.raises(UniformError, match="hp_eye"):
        set_uniforms(program, {"hp_eye": (0.0, 0.0, 1.0)})
    ubo = UniformBlock(gpu.ctx, render_interface.CAMERA_BLOCK_NAME, layout, render_interface.UBO["CAMERA"])
    try:
        view = View(np.eye(4), np.eye(4), 8, 4)
        ubo.write(camera_values(view))
        data = ubo.buffer.read()
        assert np.frombuffer(data[160:168], np.float32).tolist() == [8.0, 4.0]
        assert_binds_where_declared(gpu, ubo, program, block, render_interface.UBO["CAMERA"])
    finally:
        ubo.release()


def test_packings_shared_with_python_fit_what_they_pack():
    """The voxel codes hold every coordinate of the largest grid, the point-end words fill a
    uint, and ShortCut's extra layers are the slots the shaders name."""
    from hair_preview.addon.render import shader_interface as si
    from hair_preview.addon.render.passes.shortcut import EXTRA_LAYERS
    from hair_preview.addon.render.volume.grid import MAX_RESOLUTION
    assert MAX_RESOLUTION <= 1 << si.VOXEL_CODE_BITS and 3 * si.VOXEL_CODE_BITS <= 32
    assert si.POINT_END_BITS * si.POINTS_PER_END_WORD == 32
    assert sorted(si.SHORTCUT_SLOTS.values()) == list(range(EXTRA_LAYERS))
