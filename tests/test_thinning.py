"""The thinned level of detail: the strand order (strand_order.py), the share rule and its fade
(thinning.py), and what the renderer draws with them."""
import math

import numpy as np
import pytest

from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.jobs import render_job
from hair_preview.addon.metrics import image_error
from hair_preview.addon.render import HairObject, Renderer, Settings, View
from hair_preview.addon.render.strand_order import ranks, strand_order
from hair_preview.addon.render.thinning import (FULL, FULL_UNIFORM, HAIR_AREA, groom_layers, strand_share,
                                                strands_drawn, thinning)

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)


@pytest.fixture(scope="module")
def groom():
    return scalp_groom(6000, 10, "wavy", seed=7)


def _regions(roots: np.ndarray, sectors: int = 8) -> np.ndarray:
    """A scalp region per root: its azimuth sector and whether it is above the scalp's middle."""
    azimuth = np.arctan2(roots[:, 1], roots[:, 0])
    sector = ((azimuth + np.pi) / (2 * np.pi) * sectors).astype(int) % sectors
    return sector * 2 + (roots[:, 2] > np.median(roots[:, 2]))


def test_every_prefix_of_the_order_is_an_even_subset_of_the_scalp(groom):
    """Strand density per scalp region of a prefix within 12 % of the whole groom's at shares
    down to 5 % (a random shuffle is off by 20-40 % there), guides and follow hairs alike."""
    roots = groom.points[groom.offsets[:-1]]
    order = strand_order(roots)
    assert np.array_equal(np.sort(order), np.arange(groom.strand_count)), "a permutation"
    regions = _regions(roots)
    whole = np.bincount(regions, minlength=16) / groom.strand_count
    for share in (0.05, 0.1, 0.25, 0.5):
        k = math.ceil(share * groom.strand_count)
        part = np.bincount(regions[order[:k]], minlength=16) / k
        assert np.abs(part / whole - 1.0).max() < 0.12, share
    assert np.array_equal(strand_order(roots), order), "the same order every run"
    assert not np.array_equal(strand_order(roots, seed=1), order), "the seed moves it"


def test_ranks_are_each_strands_place_in_the_order():
    order = np.array([2, 0, 3, 1])
    assert np.allclose(ranks(order), [0.375, 0.875, 0.125, 0.625])
    assert strand_order(np.zeros((1, 3))).tolist() == [0] and strand_order(np.zeros((0, 3))).size == 0


def test_the_share_rule_and_its_fade_keep_the_expected_share():
    assert strand_share(0.05, 4.0, 8.0, 0.02) == pytest.approx((0.1, 0.1)), "8 of the 80 across a pixel"
    assert strand_share(1.0, 4.0, 8.0, 0.02) == (1.0, 1.0), "few enough across a pixel: every strand"
    assert strand_share(0.001, 4.0, 8.0, 0.05) == (0.05, 0.05), "the object's minimum"
    assert strand_share(0.05, 4.0, 0.0, 0.05) == (1.0, 1.0), "rule 0: the tier off"
    assert strand_share(math.inf, 4.0, 8.0, 0.05, scale=0.25) == (0.25, 1.0), "inside the hair: the budget still thins"
    assert strand_share(0.05, 4.0, 8.0, 0.02, scale=0.5) == pytest.approx((0.05, 0.1)), "and is not widened for"
    share, widen = strand_share(0.05, 80.0, 8.0, 0.001, max_layers=8.0)
    assert (share, widen) == pytest.approx((0.005, 0.05)), "a deep groom keeps 8 layers of coverage"
    assert strand_share(0.05, 6.0, 8.0, 0.001, max_layers=8.0) == pytest.approx((8 * 0.05 / 6, 8 * 0.05 / 6))
    assert groom_layers(1000, 0.2, 1e-3, 0.5) == pytest.approx(1000 * 0.2 * 1e-3 / (HAIR_AREA * 0.25))
    capped = thinning(0.01, 0.5, "width", widen_share=0.1)
    assert capped.share == 0.01 and capped.width_scale == pytest.approx(10.0)
    assert thinning(1.0, 0.5, "width") is FULL and FULL.uniform() == FULL_UNIFORM
    for p in (0.02, 0.1, 0.5, 0.9, 0.999):
        t = thinning(p, 0.5, "width")
        u = (np.arange(100000) + 0.5) / 100000
        fade = np.clip((t.fade_to - u) / (t.fade_to - t.fade_from), 0.0, 1.0)
        assert fade.mean() == pytest.approx(p, abs=2e-4), "the ramp integrates to the share"
        assert t.fade_to <= 1.0 and t.width_scale == pytest.approx(1.0 / p)
        assert strands_drawn(t, 1000) == min(1000, math.ceil(t.fade_to * 1000))
    both = thinning(0.25, 0.5, "both")
    assert (both.width_scale, both.opacity_scale) == (2.0, 2.0)
    assert thinning(0.25, 0.5, "opacity").width_scale == 1.0


# ---- what the renderer draws --------------------------------------------------------------------

W, H = 200, 150


def _view(distance):
    return View.look_at((0.0, -distance, -0.05), (0.0, 0.0, -0.05), fov_y_deg=30, width=W, height=H)


@pytest.fixture(scope="module")
def renderer(gpu):
    kept = Renderer(gpu)
    yield kept
    kept.release()


def _frame(renderer, groom, distance, settings):
    view = _view(distance)
    return renderer.render([HairObject("groom", groom, version=1)], view, render_job.default_lights(view),
                           settings, read=("color",))


def test_a_share_keeps_the_grooms_coverage_and_changes_nothing_on_the_gpu(renderer, groom):
    """Widened by 1/p, the thinned strands cover what all of them cover (mean coverage within
    3 %); a new share is a new draw count: nothing is
    uploaded, the object's state is reused, fewer segments are drawn."""
    full = {d: _frame(renderer, groom, d, Settings(lod="raster")) for d in (1.0, 2.0, 4.0)}
    for distance, frame in full.items():
        thin = _frame(renderer, groom, distance, Settings(lod="thinned", lod_strands_per_px=8.0))
        entry = thin.report["objects"][0]
        assert entry["tier"] == "thinned" and 0.05 <= entry["share"] < 0.5
        assert thin.coverage.mean() == pytest.approx(frame.coverage.mean(), rel=0.03), distance
        assert (thin.report["uploaded_bytes"], entry["gpu_state"]) == (0, "reused")
        drawn = thin.report["drawn_segments"] / frame.report["drawn_segments"]
        assert entry["share"] <= drawn <= 1.5 * entry["share"] + 1e-3, "the prefix the share and its fade need"
    assert full[1.0].report["drawn_segments"] == groom.segment_count


def test_a_share_of_one_draws_todays_image_bit_for_bit(renderer, groom):
    """Auto with strands wide enough for every one of them is the forced full groom, exactly."""
    every = _frame(renderer, groom, 1.0, Settings(lod="raster"))
    auto = _frame(renderer, groom, 1.0, Settings(lod="auto", lod_volume_px=0.0, lod_raster_px=1.0,
                                                   lod_strands_per_px=1e4))
    assert auto.report["objects"][0]["tier"] == "strands" and auto.report["objects"][0]["share"] == 1.0
    assert np.array_equal(auto.color, every.color) and np.array_equal(auto.depth, every.depth)


def test_a_dolly_through_the_tiers_has_no_step_above_twice_the_full_strands(gpu, groom):
    """From near to far, auto goes from every strand through the thinned share (faded by rank)
    and the volume band to the volume; its largest frame-to-frame FLIP stays within twice the
    full strands' largest (measured 1.09x)."""
    def steps(settings):
        kept = Renderer(gpu)
        try:
            frames = [_frame(kept, groom, 0.4 * (40.0 ** (i / 15)), settings) for i in range(16)]
        finally:
            kept.release()
        flips = [image_error(a.color, b.color)[0].mean_flip for a, b in zip(frames, frames[1:])]
        return flips, {o["tier"] for f in frames for o in f.report["objects"]}
    full, _ = steps(Settings(lod="raster"))
    auto, tiers = steps(Settings(lod="auto"))
    assert tiers == {"strands", "thinned", "volume"}
    assert max(auto) <= 2.0 * max(full), (max(auto), max(full))
