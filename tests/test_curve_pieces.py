"""Curves drawn as their groom tool evaluates them (issue 28): a Catmull-Rom strand's drawn centre line
lies within half a pixel of its evaluated spline, a poly strand (and far hair) is drawn as its
control polygon, bit for bit as before, at no extra cost."""
import numpy as np
import pytest

from hair_preview.addon.curve_eval import evaluated
from hair_preview.addon.render import Settings, View, render_frame
from hair_preview.addon.render.curve_subdivision import pieces_for
from hair_preview.addon.strands import StrandSet

pytestmark = pytest.mark.blender_free
SIZE = (480, 270)
CONTROL = np.array([[-0.3, 0.0, -0.05], [-0.1, 0.0, 0.08], [0.1, 0.0, -0.08], [0.3, 0.0, 0.05]])
DRAW = dict(oit_technique="lists", opaque=False, shadows=False, ambient_occlusion=False)


def _strand(kind=None, scale=1.0) -> StrandSet:
    s = StrandSet.from_counts(CONTROL * scale, 4, thickness=np.full(4, 0.01 * scale, np.float32),
                              color=np.ones((4, 3), np.float32))
    if kind:
        s.meta["curve"] = {"type": kind, "resolution": 12}
    return s


def _view(distance=1.0) -> View:
    return View.look_at((0.0, -distance, 0.0), (0.0, 0.0, 0.0), fov_y_deg=40.0, width=SIZE[0], height=SIZE[1],
                        near=0.01, far=100.0)


def _pixels(view: View, points: np.ndarray) -> np.ndarray:
    clip = view.view_projection @ np.c_[points, np.ones(len(points))].T
    ndc = clip[:2] / clip[3]
    return np.stack([(ndc[0] + 1) * 0.5 * view.width, (1 - ndc[1]) * 0.5 * view.height], axis=1)


def _to_polyline_px(points: np.ndarray, polyline: np.ndarray) -> float:
    """The largest distance from ``points`` to the 2-D ``polyline`` (exact, per segment)."""
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    t = np.clip(np.einsum("psk,sk->ps", points[:, None] - a[None], ab) / np.maximum((ab * ab).sum(1), 1e-30), 0, 1)
    return float(np.linalg.norm(points[:, None] - (a + t[..., None] * ab), axis=2).min(axis=1).max())


def test_a_catmull_rom_strand_lies_within_half_a_pixel_of_its_spline(gpu):
    """The overlay draws the spline's points at its pieces' ends: the frame is the one of those
    points drawn as a polyline (its coverage within one 8-bit step: the GPU evaluates in float32;
    the shading tangents are the control points'), and that polyline passes within half a pixel of
    the evaluated points at resolution 12 (test_curve_types.py holds this evaluation to the
    one of the application the hair was groomed in)."""
    view = _view()
    smooth = render_frame(_strand("catmull_rom"), view, settings=Settings(**DRAW), ctx=gpu)
    pieces = smooth.report["objects"][0]["curve_pieces"]
    assert 4 < pieces <= 12
    drawn = render_frame(evaluated(_strand(), pieces), view, settings=Settings(**DRAW), ctx=gpu)
    assert smooth.coverage.any() and np.abs(smooth.coverage - drawn.coverage).max() <= 1.01 / 255, "the same quads"
    at_res_12 = _pixels(view, evaluated(_strand(), 12).points.astype(np.float64))
    assert _to_polyline_px(at_res_12, _pixels(view, evaluated(_strand(), pieces).points.astype(np.float64))) < 0.5
    assert _to_polyline_px(at_res_12, _pixels(view, CONTROL)) > 2.0, "the control polygon's corners: it can fail"


def test_far_hair_and_poly_curves_draw_the_control_polygon_exactly(gpu):
    far = _view(distance=40.0)
    a = render_frame(_strand("catmull_rom"), far, settings=Settings(**DRAW), ctx=gpu)
    b = render_frame(_strand("poly"), far, settings=Settings(**DRAW), ctx=gpu)
    c = render_frame(_strand(), far, settings=Settings(**DRAW), ctx=gpu)
    assert a.report["objects"][0]["curve_pieces"] == 1
    assert a.coverage.any() and np.array_equal(a.color, c.color) and np.array_equal(b.color, c.color)


def test_pieces_grow_with_the_segment_on_screen_up_to_the_resolution():
    assert [pieces_for(px, 12) for px in (1.0, 4.0, 8.0, 50.0, 200.0, 1e6)] == [1, 1, 2, 5, 10, 12]
    assert pieces_for(float("inf"), 12) == 12 and pieces_for(float("nan"), 12) == 1
