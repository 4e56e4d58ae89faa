"""The offscreen hand-over (issue 28): only the hair's rectangle comes back, colour as half
floats, and it holds the whole frame's hair to half-float precision."""
import numpy as np
import pytest

from hair_preview.addon.render import HairObject, Renderer, Settings, View
from test_render_frame import sphere_hair

pytestmark = pytest.mark.blender_free
SIZE = (320, 180)


def _frames(gpu, strands, view, settings):
    renderer = Renderer(gpu)
    try:
        hair = [HairObject("hair", strands, 1)]
        whole = renderer.render(hair, view, settings=settings, read=("color", "depth"))
        lean = renderer.render(hair, view, settings=settings, read=("color", "depth"), hand_over=True)
    finally:
        renderer.release()
    return whole, lean


@pytest.mark.parametrize("curve", [None, {"type": "catmull_rom", "resolution": 12}])
def test_the_rectangle_holds_all_the_hair_at_half_precision(gpu, curve):
    strands = sphere_hair(strands=300, points=6)
    if curve:
        strands.meta["curve"] = curve
    view = View.look_at((0.05, -0.45, 0.05), (0.0, 0.0, -0.02), width=SIZE[0], height=SIZE[1])
    whole, lean = _frames(gpu, strands, view, Settings(shadow_map_size=256))
    x, top, w, h = lean.report["hand_over_rect"]
    assert lean.color.dtype == np.float16 and lean.color.shape == (h, w, 4) and lean.depth.shape == (h, w)
    inside = whole.color[top:top + h, x:x + w]
    outside = whole.color[..., 3].copy()
    outside[top:top + h, x:x + w] = 0.0
    assert not outside.any(), "no hair pixel outside the rectangle"
    assert 0 < w * h < 0.9 * SIZE[0] * SIZE[1]
    np.testing.assert_allclose(lean.color.astype(np.float32), inside, rtol=2 ** -10, atol=1e-4)
    np.testing.assert_array_equal(lean.depth, whole.depth[top:top + h, x:x + w])
    assert lean.report["read_back_bytes"] == 12 * w * h < 20 * SIZE[0] * SIZE[1] == whole.report["read_back_bytes"]


def test_a_frame_the_rectangle_cannot_bound_is_read_whole(gpu):
    view = View.look_at((0.0, -3.0, 0.0), (0.0, 0.0, 0.0), width=SIZE[0], height=SIZE[1])
    whole, lean = _frames(gpu, sphere_hair(strands=300, points=6), view, Settings(lod="volume", shadow_map_size=256))
    assert "hand_over_rect" not in lean.report and lean.color.shape == (SIZE[1], SIZE[0], 4)
    np.testing.assert_array_equal(lean.color, whole.color)
