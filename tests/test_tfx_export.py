"""TressFX out (issue 26): the v4 .tfx writer read back by our reader and laid out as
TressFX 4.1's loader reads it, resampling with its reported deviation, .tfxproj and
.tfxbone, and all-or-none writing."""
import os
import struct

import numpy as np
import pytest

from helpers import random_strands, uniform_strands
from hair_preview.addon.formats import hair_format, tressfx
from hair_preview.addon.formats.tfx_export import TfxOptions, export_tfx
from hair_preview.addon.formats.tfx_write import encode_tfx
from hair_preview.addon.formats.tfxbone import BoneBinding, decode_tfxbone, encode_tfxbone
from hair_preview.addon.resample import default_vertex_count, resample
from hair_preview.addon.strands import HairError, StrandSet

pytestmark = pytest.mark.blender_free


def _header(data: bytes) -> tuple:
    return struct.unpack_from("<f7I", data), struct.unpack_from("<32I", data, 32)


def test_ratboy_round_trips_bit_exact(tressfx_dir, tmp_path):
    source = os.path.join(tressfx_dir, "ratboy", "Ratboy_mohawk.tfx")
    original = open(source, "rb").read()
    assert encode_tfx(tressfx.read_tfx(source).strands) == original
    out = tmp_path / "mohawk.tfx"
    assert export_tfx(str(out), tressfx.read_tfx(source).strands).resampled.changed == 0
    assert out.read_bytes() == original


def test_every_header_field_and_array_reads_back(tmp_path):
    s = uniform_strands()
    s.uv[3 * 8 + 5] += 0.25          # one strand's UV changes along it: vertex UVs are written
    path = str(tmp_path / "all.tfx")
    export_tfx(path, s)
    data = open(path, "rb").read()
    (version, strands, verts, o_pos, o_suv, o_vuv, o_thick, o_col), reserved = _header(data)
    assert (version, strands, verts) == (4.0, 40, 8) and not any(reserved)
    assert o_pos == 160 and o_suv == o_pos + 40 * 8 * 16 and o_vuv == o_suv + 40 * 8
    assert o_thick == o_vuv + 40 * 8 * 8 and o_col == o_thick + 40 * 4
    assert all(o % 8 == 0 for o in (o_pos, o_suv, o_vuv, o_thick, o_col)) and len(data) == o_col + 40 * 8 * 16
    w = np.frombuffer(data, "<f4", 40 * 8 * 4, o_pos).reshape(40, 8, 4)[..., 3]
    assert (w[:, :2] == 0).all() and (w[:, 2:] == 1).all(), "inverse mass: the first two vertices pinned"
    np.testing.assert_array_equal(np.frombuffer(data, "<f4", 80, o_suv).reshape(40, 2), s.uv[::8])
    back = tressfx.read_tfx(path)
    assert back.version == 4 and back.arrays == ["positions", "strand_uv", "vertex_uv", "thickness", "color"]
    np.testing.assert_array_equal(back.strands.points, s.points)
    np.testing.assert_array_equal(back.strands.uv, s.uv)
    np.testing.assert_array_equal(back.strands.thickness, np.repeat(s.thickness[::8], 8))
    np.testing.assert_array_equal(back.strands.color, s.color)
    np.testing.assert_allclose(back.strands.transparency, s.transparency, atol=1e-7)


def test_odd_strand_count_keeps_arrays_aligned_and_uv_zero_without_uvs(tmp_path):
    s = uniform_strands(strands=7, n=4)
    s.uv, s.color, s.transparency = None, np.ones((28, 3), np.float32), None
    data = encode_tfx(s)
    (_, _, _, o_pos, o_suv, o_vuv, o_thick, o_col), _ = _header(data)
    assert o_suv and not o_vuv and o_thick == o_suv + 7 * 8 and o_col == o_thick + 7 * 4 + 4
    assert not np.frombuffer(data, "<f4", 14, o_suv).any(), "strand UVs always there: zeros without UVs"
    assert tressfx.decode_tfx(data).strands.transparency is None, "alpha 1 everywhere: no transparency"


def _on_polyline(points: np.ndarray, samples: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, samples, endpoint=False)[None, :, None]
    dense = (points[:-1, None] + t * (points[1:, None] - points[:-1, None])).reshape(-1, 3)
    return np.concatenate([dense, points[-1:]])


def _to_polyline(x: np.ndarray, points: np.ndarray) -> np.ndarray:
    a, b = points[:-1], points[1:]
    ab = b - a
    t = np.clip(np.einsum("xsk,sk->xs", x[:, None] - a[None], ab) / np.maximum((ab * ab).sum(1), 1e-30), 0, 1)
    return np.linalg.norm(x[:, None] - (a[None] + t[..., None] * ab[None]), axis=2).min(axis=1)


def hausdorff(p: np.ndarray, q: np.ndarray, samples: int = 64) -> float:
    """Both ways, each polyline densely sampled against the other's segments exactly."""
    return max(_to_polyline(_on_polyline(p, samples), q).max(), _to_polyline(_on_polyline(q, samples), p).max())


@pytest.mark.parametrize("smooth", [False, True])
@pytest.mark.parametrize("vertices", [4, 16])
def test_resampling_keeps_the_ends_and_its_deviation_bounds_the_measured(smooth, vertices):
    s = random_strands(30, seed=4, min_points=2, max_points=40, attributes=True)
    s.uv = np.random.default_rng(0).uniform(0, 1, (s.point_count, 2))
    done = resample(s, vertices, smooth=smooth)
    out = done.strands
    assert (out.points_per_strand == vertices).all()
    np.testing.assert_array_equal(out.points[out.offsets[:-1]], s.points[s.offsets[:-1]])
    np.testing.assert_array_equal(out.points[out.offsets[1:] - 1], s.points[s.offsets[1:] - 1])
    np.testing.assert_array_equal(out.thickness[out.offsets[:-1]], s.thickness[s.offsets[:-1]])
    measured = [hausdorff(s.points[a:b].astype(np.float64), out.points[c:d].astype(np.float64))
                for a, b, c, d in zip(s.offsets[:-1], s.offsets[1:], out.offsets[:-1], out.offsets[1:])]
    assert done.max_deviation >= max(measured) - 1e-5, "the report bounds the true deviation"
    assert done.max_deviation <= 2.0 * max(measured) + 1e-5, "and is not a loose bound"
    assert done.changed == int((s.points_per_strand != vertices).sum())
    assert done.reduced == int((s.points_per_strand > vertices).sum())


def test_strands_of_2_and_1000_points():
    t = np.linspace(0, 4 * np.pi, 1000)
    helix = np.stack([np.cos(t), np.sin(t), t / 10], axis=1)
    s = StrandSet.from_counts(np.concatenate([[[0, 0, 0], [0, 0, 1]], helix]), [2, 1000])
    done = resample(s, 16)
    line = done.strands.points[:16]
    np.testing.assert_allclose(line[:, 2], np.linspace(0, 1, 16), atol=1e-6)
    np.testing.assert_allclose(line[:, :2], 0, atol=1e-7)
    measured = hausdorff(helix, done.strands.points[16:].astype(np.float64))
    assert measured <= done.reduced_max_deviation + 1e-5 and done.reduced == 1
    sagitta = 1.0 - np.cos(4 * np.pi / 15 / 2)   # two turns of radius 1 cut into 15 chords
    assert done.reduced_max_deviation == pytest.approx(sagitta, rel=0.05), "the detail lost: the chords' sagitta"
    assert "1 had more points than 16 and lost detail" in done.summary()
    assert default_vertex_count(s) == 64, "the median (501 points) above 64: 64"


def test_uniform_hair_with_n_points_is_kept_exactly():
    s = uniform_strands(n=16)
    done = resample(s, 16, smooth=True)
    assert done.changed == 0 and done.max_deviation == 0.0 and done.strands is s


@pytest.mark.parametrize("points, counts, message", [
    ([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [1, 2], "strand 0 has 1 point(s)"),
    ([[0, 0, 0], [0, 0, 0], [1, 0, 0], [2, 0, 0]], [2, 2], "strand 0 has zero length"),
])
def test_one_point_and_zero_length_strands_are_refused(tmp_path, points, counts, message):
    path = tmp_path / "bad.tfx"
    path.write_bytes(b"old")
    with pytest.raises(HairError, match=message.replace("(", r"\(").replace(")", r"\)")):
        export_tfx(str(path), StrandSet(points=np.array(points, np.float32),
                                        offsets=np.concatenate([[0], np.cumsum(counts)])))
    assert path.read_bytes() == b"old"


def test_project_names_the_tfx_and_round_trips_its_follow_hairs(tmp_path):
    s = uniform_strands(strands=12, n=8)
    path = str(tmp_path / "groom.tfx")
    done = export_tfx(path, s, TfxOptions(project=True, follow=3, follow_radius=0.5, tip_separation=2.0))
    assert done.paths == [path, str(tmp_path / "groom.tfxproj")]
    group = tressfx.parse_tfxproj(str(tmp_path / "groom.tfxproj")).groups[0]
    assert (group.tfx, group.follow, group.follow_radius, group.tip_separation) == ("groom.tfx", 3, 0.5, 2.0)
    sets = tressfx.read_tfxproj(str(tmp_path / "groom.tfxproj"))
    assert sets[0].strand_count == 12 * 4
    np.testing.assert_array_equal(sets[0].points.reshape(12, 4, 8, 3)[:, 0], s.points.reshape(12, 8, 3))


def test_tfxbone_round_trip_and_what_tressfx_asserts():
    bones = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], np.int32)
    weights = np.array([[0.7, 0.3, 0, 0], [1.0, 0, 0, 0]], np.float32)
    data = encode_tfxbone(BoneBinding(["Head", "Jaw"], bones, weights))
    assert struct.unpack_from("<iii", data) == (2, 0, 5) and data[12:17] == b"Head\0"
    assert len(data) == 4 + (8 + 5) + (8 + 4) + 4 + 2 * 36
    back = decode_tfxbone(data)
    assert back.names == ["Head", "Jaw"]
    np.testing.assert_array_equal(back.bones, bones)
    np.testing.assert_array_equal(back.weights, weights)
    with pytest.raises(HairError, match="positive first weight"):
        encode_tfxbone(BoneBinding(["Head"], np.zeros((1, 4), np.int32), np.zeros((1, 4), np.float32)))
    with pytest.raises(HairError, match="at most 127 bytes"):
        encode_tfxbone(BoneBinding(["x" * 128], np.zeros((1, 4), np.int32), np.eye(1, 4, dtype=np.float32)))
    with pytest.raises(HairError, match="strand count 99 at offset"):
        decode_tfxbone(data[:29] + struct.pack("<i", 99) + data[33:])
    with pytest.raises(HairError, match=r"bone count 1000000000 does not fit"):
        decode_tfxbone(struct.pack("<i", 10 ** 9))


def test_a_failed_export_leaves_every_old_file(tmp_path):
    path = tmp_path / "groom.tfx"
    for name in ("groom.tfx", "groom.tfxproj", "groom.tfxbone"):
        (tmp_path / name).write_bytes(b"old")
    bad = BoneBinding(["Head"], np.zeros((12, 4), np.int32), np.zeros((12, 4), np.float32))
    with pytest.raises(HairError, match="positive first weight"):
        export_tfx(str(path), uniform_strands(strands=12), TfxOptions(project=True), bad)
    assert all((tmp_path / n).read_bytes() == b"old" for n in ("groom.tfx", "groom.tfxproj", "groom.tfxbone"))
    assert sorted(os.listdir(tmp_path)) == ["groom.tfx", "groom.tfxbone", "groom.tfxproj"], "no temporaries"
