"""TressFX out from the command line (issue 26): ``convert IN OUT.tfx`` and its flags, the
one-line errors, companions that are inputs."""
import os

import pytest

from helpers import one_error_line, random_strands, run_cli, uniform_strands
from hair_preview.addon.formats import hair_format, tressfx
from hair_preview.addon.formats.tfx_export import TfxOptions, export_tfx


def test_ratboy_converts_bit_exact(tressfx_dir, tmp_path):
    source = os.path.join(tressfx_dir, "ratboy", "Ratboy_mohawk.tfx")
    out = tmp_path / "mohawk.tfx"
    res = run_cli("convert", source, out)
    assert res.returncode == 0, res.stderr
    assert out.read_bytes() == open(source, "rb").read()
    assert res.stderr == f"note: {out}: 2228 strands of 32 vertices written as they are\n"


def test_convert_a_hair_file_to_tfx_with_flags(tmp_path):
    source = tmp_path / "in.hair"
    hair_format.write(str(source), random_strands(20, seed=2, min_points=3, max_points=30))
    out = tmp_path / "out.tfx"
    res = run_cli("convert", source, out, "--vertices", "8", "--smooth", "--project", "--follow-hairs", "2",
                  "--follow-radius", "0.1")
    assert res.returncode == 0, res.stderr
    assert res.stderr.startswith(f"note: {out}: ") and "resampled to 8 vertices (smooth)" in res.stderr
    assert tressfx.read_tfx(str(out)).strands.strand_count == 20
    assert len(tressfx.read_tfxproj(str(tmp_path / "out.tfxproj"))[0].offsets) == 61


@pytest.mark.parametrize("args, flag, message", [
    (["--vertices", "12"], "--vertices", "must be 4, 8, 16, 32 or 64"),
    (["--vertices", "128"], "--vertices", "got 128"),
    (["--tolerance", "nan"], "--tolerance", "must be finite"),
    (["--follow-hairs", "2"], "--follow-hairs", "give --project too"),
])
def test_bad_tfx_flags_get_one_line(tmp_path, args, flag, message):
    source = tmp_path / "in.hair"
    hair_format.write(str(source), random_strands(5))
    one_error_line(run_cli("convert", source, tmp_path / "out.tfx", *args), f"error: {flag}: ", message)
    assert not (tmp_path / "out.tfx").exists()


def test_tfx_flags_with_another_output_and_a_read_only_format_are_refused(tmp_path):
    source = tmp_path / "in.hair"
    hair_format.write(str(source), random_strands(5))
    one_error_line(run_cli("convert", source, tmp_path / "out.hair", "--smooth"), "--smooth", "a .tfx output only")
    one_error_line(run_cli("convert", source, tmp_path / "out.tfxproj"), "out.tfxproj", "read here, not written")
    export_tfx(str(tmp_path / "groom.tfx"), uniform_strands(strands=3), TfxOptions(project=True))
    project = tmp_path / "groom.tfxproj"
    one_error_line(run_cli("convert", project, tmp_path / "groom.tfx", "--project"),
                   "groom.tfxproj: the .tfxproj is an input of this command")
    one_error_line(run_cli("convert", project, tmp_path / "groom.tfx"), "groom.tfx: OUT is an input")
