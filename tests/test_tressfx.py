import os
import struct

import numpy as np
import pytest

from hair_preview.addon.strands import HairError
from hair_preview.addon.formats import tressfx

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)

ASSETS = [  # (file, version, guides, vertices per strand) as DESIGN.md gives them
    ("ponytail/front_top.tfx", 3, 876, 16),
    ("ponytail/side.tfx", 3, 3066, 16),
    ("ponytail/back.tfx", 3, 517, 16),
    ("ponytail/tail.tfx", 3, 255, 16),
    ("bear/bear.tfx", 3, 48113, 4),
    ("testhair1/TestHair1.tfx", 3, 10027, 4),
    ("ratboy/Ratboy_mohawk.tfx", 4, 2228, 32),
]


@pytest.mark.parametrize("name, version, guides, verts", ASSETS)
def test_assets_load_with_their_counts(tressfx_dir, name, version, guides, verts):
    asset = tressfx.read_tfx(os.path.join(tressfx_dir, name))
    assert asset.version == version
    assert asset.strands.strand_count == guides
    assert (asset.strands.points_per_strand == verts).all()
    assert np.isfinite(asset.strands.points).all()


@pytest.mark.parametrize("project, guides", [("ponytail/ponytail.tfxproj", 4714),
                                             ("bear/bear.tfxproj", 48113),
                                             ("testhair1/TestHair1.tfxproj", 10027)])
@pytest.mark.parametrize("follow", [None, 0, 2])
def test_follow_generation_counts(tressfx_dir, project, guides, follow):
    path = os.path.join(tressfx_dir, project)
    groups = tressfx.read_tfxproj(path, follow=follow)
    per_guide = 4 if follow is None else follow  # every shipped project asks for 4
    assert sum(g.strand_count for g in groups) == guides * (1 + per_guide)
    if project.startswith("ponytail"):
        assert [g.name for g in groups] == ["front-and-top", "side", "back", "tail"]


def test_follow_hairs_start_in_the_root_disc_and_spread_toward_tip(tressfx_dir):
    guides = tressfx.read_tfx(os.path.join(tressfx_dir, "ponytail/tail.tfx")).strands
    out = tressfx.generate_follow_hairs(guides, 3, radius=0.4, tip_separation=5.0, seed=7)
    p = out.points.reshape(guides.strand_count, 4, 16, 3)
    g = p[:, 0]
    root_off = p[:, 1:, 0] - g[:, None, 0]
    tip_off = p[:, 1:, -1] - g[:, None, -1]
    assert (np.linalg.norm(root_off, axis=-1) <= 0.4 + 1e-4).all()
    root_dir = g[:, 1] - g[:, 0]
    root_dir /= np.linalg.norm(root_dir, axis=1, keepdims=True)
    assert np.abs(np.einsum("sfk,sk->sf", root_off, root_dir)).max() < 1e-4, "offset leaves the root plane"
    assert np.allclose(tip_off, root_off * 6.0, atol=1e-3)
    again = tressfx.generate_follow_hairs(guides, 3, 0.4, 5.0, seed=7)
    assert np.array_equal(again.points, out.points)


def test_tfxsim_settings(tressfx_dir):
    sim = tressfx.read_tfxsim(os.path.join(tressfx_dir, "bear/bear.tfxsim"))
    assert sim.damping == pytest.approx(0.1)
    assert sim.stiffnessForLocalShapeMatching == pytest.approx(0.9)
    assert sim.globalShapeMatchingEffectiveRange == pytest.approx(0.5)
    assert sim.lengthConstraintIterations == 3


def _v3(strands=2, verts=4, truncate=0):
    header = struct.pack("<fII", 3.0, strands, verts) + b"\0" * (144 - 12) + struct.pack("<6I", 296, 0, 0, 0, 0, 0)
    header += b"\0" * (296 - len(header))
    pts = np.random.default_rng(0).normal(size=(strands * verts, 3)).astype("<f4").tobytes()
    data = header + pts
    return data[: len(data) - truncate]


def test_synthetic_v3_and_bad_headers():
    assert tressfx.decode_tfx(_v3()).strands.point_count == 8
    with pytest.raises(HairError, match="truncated: vertices"):
        tressfx.decode_tfx(_v3(truncate=5), "x.tfx")
    with pytest.raises(HairError, match="version field"):
        tressfx.decode_tfx(struct.pack("<f", 7.0) + _v3()[4:], "x.tfx")
    with pytest.raises(HairError, match="vertices per strand"):
        tressfx.decode_tfx(_v3(verts=1000), "x.tfx")
