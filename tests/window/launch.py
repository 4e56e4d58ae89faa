"""Host side of the real windows (tools/blender-window): which open here, and one run of a
window script in one of them, its files brought back to an artifacts folder.

Blender 3.4 runs this checkout as a legacy add-on (the dev venv's packages and its link to the
checkout on sys.path); the 4.3.2 and 5.2.2 windows run the extension zip installed into a fresh user
folder inside the chroot, where the scripts and their output travel through ROOT/tmp."""
import glob
import json
import os
import shutil
import signal
import subprocess
import tempfile

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TOOL = os.path.join(REPO, "tools", "blender-window")
SCRIPTS = os.path.dirname(os.path.abspath(__file__))
VENV_SITE = glob.glob(os.path.join(REPO, ".venv", "lib", "python3.*", "site-packages"))
WINDOWS = ("3.4", "4.3-opengl", "4.3-vulkan", "5.2-opengl", "5.2-vulkan")
SETUP = {"3.4": "make blender-3.4", **{window: "make blender-chroot" for window in WINDOWS[1:]}}
SUITES = {"4.3": "trixie", "5.2": "sid"}    # tools/blender-chroot --suite, per Blender version


def chroot_tool(window: str) -> list:
    """tools/blender-chroot for the chroot ``window`` (4.3-*, 5.2-*) runs in."""
    return [os.path.join(REPO, "tools", "blender-chroot"), "--suite", SUITES[window.split("-")[0]]]


def missing(window: str):
    """None when ``window`` opens here, else why not (naming what sets it up)."""
    found = subprocess.run([TOOL, "check", window], capture_output=True, text=True)
    return None if found.returncode == 0 else found.stderr.strip() or f"{window}: `{SETUP[window]}` sets it up"


class Session:
    """One window kind's Blender with a user folder of its own; files under ``artifacts``."""

    def __init__(self, window: str, artifacts: str):
        self.window, self.artifacts = window, artifacts
        os.makedirs(artifacts, exist_ok=True)
        if window == "3.4":
            self.work = self.inside = artifacts
            self.scripts = SCRIPTS
            self.site = [*VENV_SITE, os.path.join(REPO, ".venv", "links")]
        else:
            root = subprocess.run([*chroot_tool(window), "path"], check=True,
                                  capture_output=True, text=True).stdout.strip()
            self.work = tempfile.mkdtemp(prefix="hair-preview-window-", dir=os.path.join(root, "tmp"))
            self.inside = "/tmp/" + os.path.basename(self.work)
            shutil.copytree(SCRIPTS, os.path.join(self.work, "scripts"), ignore=shutil.ignore_patterns("__pycache__"))
            self.scripts = self.inside + "/scripts"
            self.site = []
        self.home = self.inside + "/home"
        os.makedirs(os.path.join(self.work, "home"), exist_ok=True)

    def install_zip(self, zip_path: str) -> subprocess.CompletedProcess:
        """4.3 and 5.2: install (and enable) the extension zip in this session's user folder."""
        shutil.copy(zip_path, os.path.join(self.work, "hair_preview.zip"))
        return subprocess.run([*chroot_tool(self.window), "run", "--", "env",
                               f"HOME={self.home}", "blender", "--command", "extension", "install-file",
                               "-r", "user_default", "-e", f"{self.inside}/hair_preview.zip"],
                              capture_output=True, text=True, timeout=300)

    def run(self, script: str, name: str, args=(), env=None, size="800x600", timeout=600):
        """Run ``script`` in a window; its OUT folder is ``artifacts/name``, Blender's output goes
        to ``artifacts/name.log`` as it comes. Returns (that output, the folder, its
        result.json or None). Past ``timeout`` seconds the whole process group is killed
        (xvfb-run's Xvfb and Blender with it)."""
        out_inside = f"{self.inside}/{name}"
        here = os.path.join(self.work, name)
        shutil.rmtree(here, ignore_errors=True)
        env_args = [arg for key, value in {"HOME": self.home, **(env or {})}.items()
                    for arg in ("-e", f"{key}={value}")]
        site = [arg for path in self.site for arg in ("--site", path)]
        command = [TOOL, "run", self.window, "-s", size, *env_args, "--", "--python",
                   f"{self.scripts}/{script}", "--", "--out", out_inside, *site, *map(str, args)]
        log_path = os.path.join(self.artifacts, f"{name}.log")
        with open(log_path, "w") as log:
            process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
            try:
                process.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
                log.write(f"\ntimed out after {timeout} s: killed\n")
        with open(log_path, errors="replace") as log:
            output = log.read()
        target = os.path.join(self.artifacts, name)
        if here != target:
            shutil.rmtree(target, ignore_errors=True)
            if os.path.isdir(here):
                shutil.copytree(here, target)
        result = os.path.join(target, "result.json")
        if not os.path.isfile(result):
            return output, target, None
        with open(result) as handle:
            return output, target, json.load(handle)

    def close(self):
        if self.work != self.artifacts:
            shutil.rmtree(self.work, ignore_errors=True)


def bench_flags(parser, windows: str, size: str, timeout: int) -> None:
    """A window bench's shared flags: --windows, --size, --timeout (seconds per window), --repo
    (the checkout whose `make extension` zip the 4.3 and 5.2 windows run) and --offscreen
    (HAIR_PREVIEW_OFFSCREEN=1: the offscreen path in OpenGL windows too)."""
    parser.add_argument("--windows", default=windows, help="of " + ", ".join(WINDOWS))
    parser.add_argument("--size", default=size)
    parser.add_argument("--timeout", type=int, default=timeout, help="seconds per window")
    parser.add_argument("--repo", default=REPO, help="the checkout whose `make extension` zip is measured")
    parser.add_argument("--offscreen", action="store_true",
                        help="force the offscreen path (HAIR_PREVIEW_OFFSCREEN=1) in OpenGL windows too")


def bench_windows(args, name: str, script: str, script_args):
    """``script``'s run in each of ``args.windows`` (bench_flags) that opens here, artefacts in
    out/windows/NAME-<window>[-offscreen]: yields (window, result, failed) of each, having said on
    stdout which windows were skipped and which runs failed (result None or holding "error")."""
    for window in args.windows.split(","):
        why = missing(window)
        if why:
            print(f"{window}: skipped: {why}")
            continue
        folder_name = f"{name}-{window}" + ("-offscreen" if args.offscreen else "")
        output, folder, result = bench_run(window, os.path.join(REPO, "out", "windows", folder_name), script,
                                           script_args, args.size, args.timeout, args.repo,
                                           {"HAIR_PREVIEW_OFFSCREEN": "1"} if args.offscreen else None)
        failed = result is None or "error" in result
        if failed:
            print(f"{window}: failed ({folder}.log): {(result or {}).get('error') or output[-2000:]}")
        yield window, result, failed


def bench_run(window: str, folder: str, script: str, args, size: str, timeout: int, repo: str = REPO,
              env=None) -> tuple:
    """A benchmark's run of ``script`` in a fresh ``window`` (the zip of ``repo``'s ``make extension``
    installed where the window takes the extension; ``env``: Blender's extra environment):
    (output, its folder, result), or (why it failed, None, None)."""
    session = Session(window, folder)
    try:
        if window != "3.4":
            built = subprocess.run(["make", "--no-print-directory", "extension"], cwd=repo, capture_output=True,
                                   text=True)
            zips = glob.glob(os.path.join(repo, "dist", "hair_preview-*-linux_x64.zip"))
            if built.returncode != 0 or len(zips) != 1:
                return f"`make extension` failed: {built.stderr[-2000:]}", None, None
            installed = session.install_zip(zips[0])
            if installed.returncode != 0:
                return f"installing the zip failed: {installed.stdout[-2000:]}{installed.stderr[-2000:]}", None, None
        return session.run(script, "run", list(args), env=env, size=size, timeout=timeout)
    finally:
        session.close()
