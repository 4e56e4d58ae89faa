"""A frame built in slices (render/slicing.py: strand draws cut into short calls, the waits
done with the GIL released) is the frame drawn whole, pixel for pixel, in every technique and
with tiled fragment lists; abandoning it mid-frame raises and leaves the renderer drawing the
next frame exactly. (How long the UI thread waits while one builds is measured in
tests/bench/bench_slicing.py and the real-window bench, not here.)"""
from __future__ import annotations

import numpy as np
import pytest

from hair_preview.addon.gpu.gpu_wait import finish_released
from hair_preview.addon.render import HairObject, Renderer, Settings
from hair_preview.addon.render.slicing import FrameAbandoned, Slices
from test_render_frame import FAST, framed, sphere_hair, sun

CASES = {"lists": {}, "lists tiled": {"node_budget_bytes": 16 * 2000}, "shortcut": {"oit_technique": "shortcut"},
         "opaque": {"oit_technique": "opaque"}}
READ = ("color", "depth")


def _sliced(renderer, slices):
    renderer.slices = slices
    slices.wait = lambda: finish_released(renderer.gpu.ctx)
    return slices


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_sliced_frame_is_the_whole_frame(gpu, case):
    hair = HairObject("h", sphere_hair(seed=3, transparency=0.3), 1)
    view, settings = framed(hair.strands, 160), Settings(**FAST, **CASES[case])
    renderer = Renderer(gpu)
    try:
        whole = renderer.render(hair, view, [sun()], settings, read=READ)
        slices = _sliced(renderer, Slices(budget_s=1e-6))        # the smallest slices
        sliced = renderer.render(hair, view, [sun()], settings, read=READ)
    finally:
        renderer.release()
    assert slices.calls > 8
    np.testing.assert_array_equal(sliced.color, whole.color)
    np.testing.assert_array_equal(sliced.depth, whole.depth)


def test_an_abandoned_frame_raises_and_the_next_frame_is_whole(gpu):
    hair = HairObject("h", sphere_hair(seed=4, transparency=0.3), 1)
    view, settings = framed(hair.strands, 160), Settings(**FAST)
    renderer = Renderer(gpu)
    try:
        whole = renderer.render(hair, view, [sun()], settings, read=READ)
        calls = []
        _sliced(renderer, Slices(budget_s=1e-6, abandoned=lambda: calls.append(1) or len(calls) > 3))
        moved = framed(hair.strands, 160, direction=(0.4, 1.0, 0.0))
        with pytest.raises(FrameAbandoned):
            renderer.render(hair, moved, [sun()], settings, read=READ)
        renderer.slices = None
        again = renderer.render(hair, view, [sun()], settings, read=READ)
    finally:
        renderer.release()
    np.testing.assert_array_equal(again.color, whole.color)
    np.testing.assert_array_equal(again.depth, whole.depth)
