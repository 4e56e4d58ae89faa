"""Outputs: every failure around the final rename is the one-line error, a render's
files are written all or none, modes follow the umask (a replaced file keeps its
own), an output that is an input is refused, and an interrupt leaves no temporary."""
import os
import signal
import stat
import subprocess
import sys
import textwrap

import pytest

from hair_preview.addon.strands import HairError
from hair_preview.addon.files import atomic_write
from hair_preview.addon.formats import hair_format as hf
from helpers import REPO, one_error_line, random_strands, run_cli


@pytest.fixture
def good(tmp_path_factory):
    path = tmp_path_factory.mktemp("in") / "good.hair"
    hf.write(str(path), random_strands(20, seed=1))
    return path


def _no_temporaries(folder):
    return not [n for n in os.listdir(folder) if n.startswith(atomic_write.TEMP_PREFIX)]


@pytest.mark.parametrize("target, message", [
    ("{tmp}/folder", "{tmp}/folder: is a folder"),
    ("{tmp}/new/", "{tmp}/new/: names a folder, not a file"),
    ("", "error: OUT: the output path is empty"),
    ("{tmp}/fifo", "{tmp}/fifo: is a FIFO"),
    ("{tmp}/" + "n" * 256, "longer than the 255 bytes this folder allows"),
])
def test_unwritable_targets_are_one_line_errors(tmp_path, good, target, message):
    (tmp_path / "folder").mkdir()
    os.mkfifo(tmp_path / "fifo")
    before = sorted(os.listdir(tmp_path))
    one_error_line(run_cli("convert", good, target.format(tmp=tmp_path)), message.format(tmp=tmp_path))
    assert sorted(os.listdir(tmp_path)) == before


def test_a_name_too_long_for_the_temporary_still_writes(tmp_path, good):
    name = "h" * 250 + ".hair"  # 255 bytes: the name fits, ".~name.xxxxxxxx" would not
    res = run_cli("convert", good, tmp_path / name)
    assert res.returncode == 0, res.stderr
    assert os.listdir(tmp_path) == [name]


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="needs root to act as two users")
def test_another_users_file_in_a_sticky_folder_is_refused(good):
    import shutil
    import tempfile
    shared = tempfile.mkdtemp(prefix="hp-sticky-", dir="/tmp")  # a folder every user can reach
    try:
        os.chmod(shared, 0o1777)
        source = shutil.copy(good, os.path.join(shared, "in.hair"))
        theirs = os.path.join(shared, "out.hair")
        with open(theirs, "wb") as handle:
            handle.write(b"someone else's")
        os.chown(theirs, 4321, 4321)
        # The interpreter and its lazily imported modules live under root's 0700 home: run the
        # verb once as root (imports), then as user 1234.
        script = ("import os, sys\nfrom hair_preview.addon.cli import main\n"
                  "assert main(['convert', sys.argv[1], sys.argv[3]]) == 0\n"
                  "os.setegid(1234)\nos.seteuid(1234)\nsys.exit(main(['convert', sys.argv[1], sys.argv[2]]))")
        res = subprocess.run([sys.executable, "-c", script, source, theirs, os.path.join(shared, "warm.hair")],
                             capture_output=True, text=True, cwd=REPO, timeout=120)
        one_error_line(res, f"{theirs}: belongs to another user in a sticky shared folder")
        with open(theirs, "rb") as handle:
            assert handle.read() == b"someone else's"
        assert sorted(os.listdir(shared)) == ["in.hair", "out.hair", "warm.hair"]
    finally:
        shutil.rmtree(shared)


def test_a_failed_rename_is_an_error_and_the_batch_is_put_back(tmp_path, monkeypatch):
    first, second = tmp_path / "a.exr", tmp_path / "b.json"
    first.write_bytes(b"old a")
    real_replace = os.replace

    def failing_replace(src, dst):
        if str(dst) == str(second):
            raise PermissionError(1, "Operation not permitted")
        real_replace(src, dst)
    monkeypatch.setattr(atomic_write.os, "replace", failing_replace)
    with pytest.raises(HairError, match="cannot replace the file") as err:
        with atomic_write.staged_outputs() as batch:
            for path in (first, second):
                with open(batch.add(str(path)), "wb") as handle:
                    handle.write(b"new")
    assert err.value.path == str(second)
    assert first.read_bytes() == b"old a", "the first output was renamed and not put back"
    assert sorted(os.listdir(tmp_path)) == ["a.exr"]


@pytest.fixture(scope="module")
def small_hair(tmp_path_factory):
    from hair_preview.addon.groom import scalp_groom
    path = tmp_path_factory.mktemp("render") / "groom.hair"
    hf.write(str(path), scalp_groom(500, 6, "wavy", seed=2))
    return path


@pytest.mark.parametrize("bad", [["--png", "{tmp}/missing/f.png"], ["--report", "{tmp}/folder"],
                                 ["--png", ""]])
def test_a_bad_png_or_report_path_leaves_the_existing_exr(tmp_path, small_hair, bad):
    (tmp_path / "folder").mkdir()
    exr = tmp_path / "f.exr"
    exr.write_bytes(b"last night's frame")
    args = [a.format(tmp=tmp_path) for a in bad]
    res = run_cli("render", small_hair, "--out", exr, *args, "--width", 32, "--height", 24)
    one_error_line(res, args[1] or f"{args[0]}: the output path is empty")
    assert exr.read_bytes() == b"last night's frame"
    assert sorted(os.listdir(tmp_path)) == ["f.exr", "folder"]


def test_a_png_that_fails_while_writing_leaves_the_existing_exr(tmp_path, gpu):
    """The failure the checks before the render cannot see (a full disk, say): the EXR
    already written is a temporary until every file is, and goes with the rest."""
    from hair_preview.addon.jobs import render_job
    from hair_preview.addon.groom import scalp_groom
    from hair_preview.addon.render.settings import Settings
    strands = scalp_groom(200, 4)
    view = render_job.auto_view(strands, 32, 24)
    exr, png = tmp_path / "f.exr", tmp_path / "f.png"
    exr.write_bytes(b"last night's frame")

    def full_disk(path, rgba):
        raise HairError("cannot write (No space left on device)", path)
    with pytest.raises(HairError, match="No space left") as err:
        render_job.render_to_files(strands, view, render_job.default_lights(view), Settings(timing=False),
                                   str(exr), png_writer=full_disk, png_path=str(png), ctx=gpu)
    assert err.value.path == str(png), "the error names the PNG, not its temporary"
    assert exr.read_bytes() == b"last night's frame" and os.listdir(tmp_path) == ["f.exr"]


def test_new_files_follow_the_umask_and_replaced_files_keep_their_mode(tmp_path, small_hair):
    def umask_027():
        os.umask(0o027)

    def run(*args):
        res = subprocess.run([sys.executable, "-m", "hair_preview", *map(str, args)], capture_output=True,
                             text=True, cwd=REPO, timeout=300, preexec_fn=umask_027)
        assert res.returncode == 0, res.stderr
    outs = {name: tmp_path / name for name in ("f.exr", "f.png", "r.json", "g.hair", "d.blend", "v.npz")}
    run("render", small_hair, "--out", outs["f.exr"], "--png", outs["f.png"], "--report", outs["r.json"],
        "--width", 32, "--height", 24)
    run("convert", small_hair, outs["g.hair"])
    run("demo-scene", outs["d.blend"], "--strands", 30, "--points", 4)
    run("voxelize", small_hair, "--res", 32, "--out", outs["v.npz"])
    for name, path in outs.items():
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o640, f"{name}: {oct(os.stat(path).st_mode)}"
    for path in outs.values():
        os.chmod(path, 0o604)
    run("render", small_hair, "--out", outs["f.exr"], "--png", outs["f.png"], "--report", outs["r.json"],
        "--width", 32, "--height", 24)
    run("convert", small_hair, outs["g.hair"])
    run("demo-scene", outs["d.blend"], "--strands", 30, "--points", 4)
    for name in ("f.exr", "f.png", "r.json", "g.hair", "d.blend"):
        assert stat.S_IMODE(os.stat(outs[name]).st_mode) == 0o604, name
    assert sorted(os.listdir(tmp_path)) == sorted(outs)


def test_an_output_that_is_an_input_is_refused(tmp_path, small_hair, tressfx_dir):
    import shutil
    keep = small_hair.read_bytes()
    one_error_line(run_cli("render", small_hair, "--out", small_hair), f"{small_hair}: --out is an input")
    one_error_line(run_cli("convert", small_hair, small_hair), f"{small_hair}: OUT is an input")
    link = tmp_path / "alias.hair"
    os.link(small_hair, link)
    one_error_line(run_cli("convert", small_hair, link), f"{link}: OUT is an input")
    exr = tmp_path / "f.exr"
    one_error_line(run_cli("render", small_hair, "--out", exr, "--report", exr),
                   f"{exr}: --report is the same file as --out")
    assert small_hair.read_bytes() == keep
    blend = tmp_path / "s.blend"
    assert run_cli("demo-scene", blend, "--strands", 20, "--points", 4).returncode == 0
    before = blend.read_bytes()
    one_error_line(run_cli("export", blend, blend), f"{blend}: OUT is an input")
    assert blend.read_bytes() == before
    for name in ("ponytail.tfxproj", "tail.tfx"):
        shutil.copy(os.path.join(tressfx_dir, "ponytail", name), tmp_path / name)
    (tmp_path / "ponytail.tfxproj").write_text("tail.tfx 1 0.4 5.0\n")
    member = tmp_path / "tail.tfx"
    one_error_line(run_cli("convert", tmp_path / "ponytail.tfxproj", member), f"{member}: OUT is an input")


_SLOW_WRITE = textwrap.dedent("""
    import sys, time
    from hair_preview.addon import cli
    from hair_preview.addon.formats import hair_format
    real_open = hair_format.atomic_open

    class Slow:
        def __init__(self, handle):
            self.handle = handle
        def write(self, data):
            self.handle.write(data)
            self.handle.flush()
            print("writing", flush=True)
            time.sleep(60)

    class slow_open:
        def __init__(self, path):
            self.inner = real_open(path)
        def __enter__(self):
            return Slow(self.inner.__enter__())
        def __exit__(self, *exc):
            return self.inner.__exit__(*exc)

    hair_format.atomic_open = slow_open
    sys.exit(cli.main(sys.argv[1:]))
""")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_an_interrupted_write_leaves_no_temporary(tmp_path, good, signum):
    out = tmp_path / "out.hair"
    out.write_bytes(b"old")
    # A Ctrl-C reaches a CLI whose SIGINT is not ignored; a background job of a non-interactive
    # shell (as CI may run us) inherits it ignored, so the child gets the default back.
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_WRITE, "convert", str(good), str(out)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert proc.stdout.readline().strip() == "writing"
        assert not _no_temporaries(tmp_path), "the write should be under way in a temporary"
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signum
    assert err.strip().splitlines() == [f"error: interrupted by {signal.Signals(signum).name}; "
                                        f"unfinished outputs removed"]
    assert out.read_bytes() == b"old" and os.listdir(tmp_path) == ["out.hair"]
