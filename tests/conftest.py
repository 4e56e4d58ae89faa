"""Shared fixtures: the shared TressFX assets, a small random StrandSet. moderngl is imported
by the GPU fixtures only, which skip without it: the pure-format tests collect and run without it."""
import os
import sys

import pytest

from helpers import DATA, random_strands


@pytest.fixture(scope="session")
def tressfx_dir():
    if not os.path.isdir(DATA):
        pytest.skip(f"shared TressFX data not found at {DATA}")
    return DATA


@pytest.fixture(scope="module")
def gpu():
    """One headless EGL context per test module (Mesa llvmpipe here, any EGL driver elsewhere)."""
    pytest.importorskip("moderngl", reason="moderngl is not installed")
    from hair_preview.addon.gpu.gl_context import create_headless_context
    try:
        context = create_headless_context()
    except Exception as exc:  # noqa: BLE001 - a machine without EGL
        pytest.skip(f"no headless GL: {exc}")
    yield context
    context.release()


@pytest.fixture
def strands():
    return random_strands()


@pytest.fixture(scope="module")
def addon():
    """The add-on registered for one test module (modules that use it say so in pytestmark)."""
    import hair_preview
    hair_preview.register()
    yield
    hair_preview.unregister()


@pytest.fixture
def empty_scene():
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


@pytest.fixture
def attached(gpu):
    """A second moderngl context attached to the standalone EGL context current on this thread,
    as ``moderngl.create_context()`` attaches to Blender's in a viewport draw handler.

    ``moderngl.create_context()`` attaches through moderngl's DefaultLoader (eglGetProcAddress,
    checked with eglGetCurrentContext) only while the process has no moderngl context yet; after
    one (``gpu``) it asks glcontext for mode="detect", which the egl backend lacks ("unknown mode")
    and the x11 one answers with GLX only. Handing the same loader over as ``context=`` attaches
    in either case.
    """
    moderngl = pytest.importorskip("moderngl", reason="moderngl is not installed")
    from _moderngl import DefaultLoader
    gpu.make_current()
    ctx = moderngl.create_context(context=DefaultLoader(), require=430)
    yield ctx
    ctx.release()


def pytest_sessionfinish(session, exitstatus):
    session.config.hair_preview_exit_status = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """The bpy 4.2 module can crash in its static destructors after Python has shut down (with
    add-on property classes registered: exit 139 after every test passed). There, end the
    process with pytest's own status once the summary is printed, before those destructors."""
    import bpy
    if bpy.app.version < (4, 3, 0) and hasattr(config, "hair_preview_exit_status"):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(config.hair_preview_exit_status)
