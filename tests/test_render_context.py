"""Our headless context must draw even when another GL context was made current since
(Blender's EEVEE / Workbench do that in background renders in the same process)."""
import numpy as np

from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.render import Settings, View, render_frame
from hair_preview.addon.gpu.gl_context import create_headless_context
from hair_preview.addon.render.volume import voxelize


def test_render_and_voxelize_make_their_context_current(gpu):
    hair = scalp_groom(800, 8, seed=4)
    view = View.frame_bbox(*hair.bbox(), width=64, height=48)
    before = render_frame(hair, view, (), Settings(), ctx=gpu)
    other = create_headless_context()  # now current on this thread, as Blender's would be
    try:
        after = render_frame(hair, view, (), Settings(), ctx=gpu)
        assert after.report["fragment_lists"]["fragments"] > 0
        assert np.allclose(after.color, before.color, atol=1e-6)
        grid = voxelize(hair, 32, "vertex", ctx=gpu)
        assert int(grid.density.sum()) == hair.point_count
    finally:
        other.release()
