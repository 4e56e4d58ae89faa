"""Shared fixtures: the shared TressFX assets, a small random StrandSet."""
import os

import pytest

from helpers import DATA, random_strands


@pytest.fixture(scope="session")
def tressfx_dir():
    if not os.path.isdir(DATA):
        pytest.skip(f"shared TressFX data not found at {DATA}")
    return DATA


@pytest.fixture
def strands():
    return random_strands()
