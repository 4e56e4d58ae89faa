"""The format registry (addon/formats/registry.py): one rule for what a file is, used by the
CLI and the Blender operators alike, and a format added by registering it, with no edit
elsewhere: a throwaway text format here goes through ``info``, ``convert`` (both ways), the
import operator's filter and import, and the exporter."""
import json

import bpy
import numpy as np
import pytest

from hair_preview.addon import cli
from hair_preview.addon.blender import hair_export, hair_io, operators
from hair_preview.addon.files.atomic_write import atomic_open
from hair_preview.addon.files.safe_input import read_file
from hair_preview.addon.formats import hair_format, registry
from hair_preview.addon.formats.base import Format, Read
from hair_preview.addon.strands import HairError, StrandSet
from helpers import random_strands

TINY_MAGIC = b"TINY1\n"


def _read_tiny(path, options):
    """One strand a line: "x y z x y z …"."""
    lines = read_file(path).decode()[len(TINY_MAGIC):].splitlines()
    rows = [np.array(line.split(), np.float32).reshape(-1, 3) for line in lines if line.strip()]
    counts = [len(r) for r in rows]
    strands = StrandSet.from_counts(np.concatenate(rows), counts, name="tiny")
    strands.validate()
    return Read([strands], {"format": "tiny", "arrays": ["points"]})


def _write_tiny(path, strands, options):
    text = TINY_MAGIC.decode() + "".join(
        " ".join(f"{v:.9g}" for v in strands.points[a:b].ravel()) + "\n"
        for a, b in zip(strands.offsets[:-1], strands.offsets[1:]))
    with atomic_open(path) as handle:
        handle.write(text.encode())
    return len(text)


TINY = Format("tiny", "Tiny Text", (".tiny",), detect=lambda head: head.startswith(TINY_MAGIC),
              read=_read_tiny, write=_write_tiny)


@pytest.fixture
def tiny():
    registry.register(TINY)
    try:
        yield TINY
    finally:
        registry.unregister("tiny")


def _tiny_file(path, strands):
    _write_tiny(str(path), strands, None)
    return path


def _cli(capsys, *args):
    code = cli.main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_the_builtin_formats_and_their_rule(tmp_path, tressfx_dir):
    assert [f.kind for f in registry.formats()] == ["hair", "tfx", "tfxproj", "blend"]
    assert registry.get("blend").opened_by_blender and registry.get("blend").read is None
    # magic bytes decide whatever the name; a format without them (.tfxproj) by its extension
    named_tfx = tmp_path / "really_hair.tfx"
    hair_format.write(str(named_tfx), random_strands(3))
    assert registry.detect(str(named_tfx)) == "hair"
    assert registry.detect(f"{tressfx_dir}/ponytail/ponytail.tfxproj") == "tfxproj"
    junk = tmp_path / "junk.hair"
    junk.write_bytes(b"NOPE" * 64)
    with pytest.raises(HairError, match=r"unknown file type \(not .hair, .tfx, .tfxproj or .blend\)"):
        registry.detect(str(junk))
    # bytes no format claims: an importer asked for formats reads them as the one the name says
    assert registry.detect(str(junk), ("tfx", "hair")) == "hair"
    assert registry.detect(str(junk), ("tfx", "tfxproj")) == "tfx"
    assert registry.for_output("x.tfx").kind == "tfx"
    assert registry.for_output("x.out").kind == "hair", "an extension no format names: the default"
    with pytest.raises(HairError, match=r"x.tfxproj: TressFX project files \(.tfxproj\) are read here, not written"):
        registry.for_output("x.tfxproj")
    assert registry.glob(("tfx", "tfxproj")) == "*.tfx;*.tfxproj"


def test_a_kind_or_extension_is_registered_once(tiny):
    with pytest.raises(ValueError, match="registered already"):
        registry.register(TINY)
    with pytest.raises(ValueError, match="belong to the 'hair' format"):
        registry.register(Format("other", "Other", (".other", ".hair"), detect=None, read=_read_tiny))
    with pytest.raises(ValueError, match="has a reader unless Blender opens it"):
        Format("bad", "Bad", (".bad",), detect=None)


def test_cli_info_and_convert_take_a_registered_format(tiny, tmp_path, capsys):
    s = random_strands(7, seed=3, attributes=False)
    src = _tiny_file(tmp_path / "in.tiny", s)
    code, out, err = _cli(capsys, "info", src)
    assert code == 0, err
    info = json.loads(out)
    assert (info["format"], info["strands"], info["points"]) == ("tiny", 7, s.point_count)
    hair = tmp_path / "out.hair"
    assert _cli(capsys, "convert", src, hair)[0] == 0
    assert np.array_equal(hair_format.read(str(hair)).strands.points, s.points)
    back = tmp_path / "back.tiny"                      # the output's extension picks the writer
    assert _cli(capsys, "convert", hair, back)[0] == 0
    assert back.read_bytes().startswith(TINY_MAGIC)
    assert np.array_equal(_read_tiny(str(back), None).sets[0].points, s.points)
    # the rule names it in its refusals, and the read options it does not take are refused
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"\0" * 32)
    code, _, err = _cli(capsys, "info", junk)
    assert code == 2 and err.strip() == f"error: {junk}: unknown file type (not .hair, .tfx, .tfxproj, .blend or .tiny)"
    code, _, err = _cli(capsys, "convert", src, tmp_path / "o.hair", "--follow", "1")
    assert code == 2 and err.strip() == f"error: --follow: applies to a .tfxproj input only ({src} is a .tiny file)"


def test_blender_operators_and_exporter_take_a_registered_format(tiny, addon, empty_scene, tmp_path):
    class IMPORT_SCENE_OT_hp_test_tiny(bpy.types.Operator, operators.ImportHairFile):
        """Import a tiny test file"""
        bl_idname = "import_scene.hp_test_tiny"
        bl_label = "Import Tiny"
        bl_options = {"REGISTER", "UNDO"}
        kinds = ("tiny",)
        filename_ext = registry.get("tiny").label
        filter_glob: operators.glob_property(kinds)
        scale: bpy.props.FloatProperty(name="Scale", default=1.0, min=1e-6)

    bpy.utils.register_class(IMPORT_SCENE_OT_hp_test_tiny)
    try:
        props = bpy.ops.import_scene.hp_test_tiny.get_rna_type().properties
        assert props["filter_glob"].default == "*.tiny"
        assert operators.menu_text(("tiny",)) == "Tiny Text (.tiny)"
        s = random_strands(5, seed=9, attributes=False)
        src = _tiny_file(tmp_path / "in.tiny", s)
        assert bpy.ops.import_scene.hp_test_tiny(filepath=str(src)) == {"FINISHED"}
        obj = next(o for o in bpy.data.objects if o.type == "CURVES")
        assert np.allclose(hair_io.object_to_strands(obj).points, s.points, atol=1e-6)
        # the .hair importer given such a file reads it as what the registry says it is
        assert bpy.ops.import_scene.cem_yuksel_hair(filepath=str(src)) == {"FINISHED"}
        assert len([o for o in bpy.data.objects if o.type == "CURVES"]) == 2
    finally:
        bpy.utils.unregister_class(IMPORT_SCENE_OT_hp_test_tiny)
    out = tmp_path / "out.tiny"                        # the exporter writes what the extension names
    hair_export.export_hair(str(out), [obj])
    assert np.allclose(_read_tiny(str(out), None).sets[0].points, s.points, atol=1e-6)
    # the built-in operators' filters come from the registry too, as they were
    assert bpy.ops.import_scene.tressfx.get_rna_type().properties["filter_glob"].default == "*.tfx;*.tfxproj"
    assert bpy.ops.import_scene.cem_yuksel_hair.get_rna_type().properties["filter_glob"].default == "*.hair"
    assert bpy.ops.export_scene.cem_yuksel_hair.get_rna_type().properties["filter_glob"].default == "*.hair"
