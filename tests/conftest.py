"""Shared fixtures: the shared TressFX assets, a small random StrandSet."""
import os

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
    from hair_preview.addon.render.gl_context import create_headless_context
    try:
        context = create_headless_context()
    except Exception as exc:  # noqa: BLE001 - a machine without EGL
        pytest.skip(f"no headless GL: {exc}")
    yield context
    context.release()


@pytest.fixture
def strands():
    return random_strands()
