import os
import struct

import numpy as np
import pytest

from hair_preview.addon.strands import HairError, StrandSet
from hair_preview.addon.formats import hair_format as hf
from helpers import random_strands

pytestmark = pytest.mark.blender_free   # no Blender in reach: the bpy 4.2 leg leaves it out (Makefile)


def _bits(data: bytes) -> int:
    return struct.unpack_from("<I", data, 12)[0]


def test_round_trip_is_bit_exact(tmp_path, strands):
    path = tmp_path / "a.hair"
    hf.write(str(path), strands)
    back = hf.read(str(path)).strands
    for key in ("points", "offsets", "thickness", "transparency", "color"):
        assert np.array_equal(getattr(back, key), getattr(strands, key)), key
    assert back.points.tobytes() == strands.points.tobytes()


def test_plain_file_has_only_classic_bits_and_reads_back(strands):
    data = hf.encode(strands, extended=False)
    assert _bits(data) & ~hf.CLASSIC_BITS == 0
    back = hf.decode(data)
    assert back.format == "hair" and back.bbox is None
    assert np.array_equal(back.strands.points, strands.points)


def test_extended_carries_bbox_tangents_and_indices(strands):
    data = hf.encode(strands, tangents=True, indices=True)
    assert len(data) >= hf.HEADER_SIZE and _bits(data) & (hf.BIT_TANGENTS | hf.BIT_INDICES | hf.BIT_BBOX)
    back = hf.decode(data)
    lo, hi = strands.bbox()
    assert np.array_equal(back.bbox[0], lo) and np.array_equal(back.bbox[1], hi)
    assert np.array_equal(back.strands.tangents, strands.computed_tangents())
    assert np.array_equal(back.indices, strands.segment_indices())
    assert back.arrays[-3:] == ["tangents", "indices", "bbox"]
    assert "tangents" in back.notes[0]


def test_leave_out_rules():
    pts = np.random.default_rng(1).normal(size=(40, 3))
    uniform = StrandSet.from_counts(pts, 4, thickness=np.full(40, 0.25), transparency=np.full(40, 0.5),
                                    color=np.tile([0.1, 0.2, 0.3], (40, 1)))
    data = hf.encode(uniform, extended=False)
    assert _bits(data) == hf.BIT_POINTS
    assert len(data) == hf.HEADER_SIZE + 40 * 12
    _, n_strands, n_points, _, segs, thick, transp, *colour = hf.HEADER.unpack_from(data)
    assert (n_strands, n_points, segs, thick, transp) == (10, 40, 3, 0.25, 0.5)
    assert np.allclose(colour, [0.1, 0.2, 0.3])
    back = hf.decode(data).strands
    assert np.array_equal(back.thickness, uniform.thickness) and np.array_equal(back.color, uniform.color)
    varied = random_strands(10, seed=2)
    assert _bits(hf.encode(varied, extended=False)) == 0x1F


def test_bit5_uvs_are_told_from_tangents():
    s = random_strands(6, seed=5, attributes=False)
    classic = hf.encode(s, extended=False)
    uv = np.random.default_rng(0).random((s.point_count, 2)).astype("<f4")
    lux = bytearray(classic)
    struct.pack_into("<I", lux, 12, _bits(classic) | hf.BIT_TANGENTS)
    back = hf.decode(bytes(lux) + uv.tobytes())
    assert "uv" in back.arrays and np.array_equal(back.strands.uv, uv)
    assert "UV" in back.notes[0]
    with pytest.raises(HairError, match="fit neither"):
        hf.decode(bytes(lux) + b"\0" * (5 * s.point_count))


@pytest.mark.parametrize("damage, message", [
    (lambda d: b"HAIX" + d[4:], "wrong magic|magic"),
    (lambda d: d[:100], "header alone"),
    (lambda d: d[:-7], "truncated"),
    (lambda d: d[:8] + struct.pack("<I", 999) + d[12:], "counts do not add up"),
])
def test_bad_files_are_refused(strands, damage, message):
    with pytest.raises(HairError, match=message):
        hf.decode(damage(hf.encode(strands)), "x.hair")


def test_nan_points_in_file_are_refused(strands):
    data = bytearray(hf.encode(strands, extended=False))
    struct.pack_into("<f", data, hf.HEADER_SIZE + 2 * strands.strand_count + 4, float("nan"))
    with pytest.raises(HairError, match="x.hair: position of point 0"):
        hf.decode(bytes(data), "x.hair")


def test_too_many_segments_is_a_clear_error():
    long = StrandSet.from_counts(np.random.default_rng(0).normal(size=(70000, 3)), [70000])
    with pytest.raises(HairError, match="strand 0 has 69999 segments"):
        hf.encode(long)


def test_failed_write_leaves_old_file_untouched(tmp_path, strands):
    path = tmp_path / "keep.hair"
    path.write_bytes(b"old contents")
    strands.points[3, 0] = np.nan
    with pytest.raises(HairError):
        hf.write(str(path), strands)
    assert path.read_bytes() == b"old contents"
    assert os.listdir(tmp_path) == ["keep.hair"]


def test_interrupted_write_leaves_no_partial_file(tmp_path):
    from hair_preview.addon.files.atomic_write import atomic_open
    path = tmp_path / "keep.hair"
    path.write_bytes(b"old contents")
    with pytest.raises(RuntimeError):
        with atomic_open(str(path)) as handle:
            handle.write(b"partial")
            raise RuntimeError("disk full")
    assert path.read_bytes() == b"old contents" and os.listdir(tmp_path) == ["keep.hair"]
    with pytest.raises(HairError, match="output folder does not exist"):
        with atomic_open(str(tmp_path / "missing" / "x.hair")) as handle:
            handle.write(b"never written")


@pytest.mark.parametrize("row", [1, 63, 64, 1087, 1088, 4999])
def test_an_array_that_varies_in_one_row_is_written(row):
    pts = np.random.default_rng(row).normal(size=(5000, 3))
    thickness = np.full(5000, 0.25)
    thickness[row] = 0.5
    colour = np.tile([0.1, 0.2, 0.3], (5000, 1))
    colour[row, 2] = 0.4
    s = StrandSet.from_counts(pts, 5, thickness=thickness, color=colour)
    back = hf.decode(hf.encode(s))
    assert _bits(hf.encode(s)) & (hf.BIT_THICKNESS | hf.BIT_COLOR) == hf.BIT_THICKNESS | hf.BIT_COLOR
    assert np.array_equal(back.strands.thickness, s.thickness) and np.array_equal(back.strands.color, s.color)


def test_bbox_in_the_header_is_numpy_min_and_max(strands):
    box = hf.decode(hf.encode(strands)).bbox
    assert np.array_equal(box[0], strands.points.min(axis=0)) and np.array_equal(box[1], strands.points.max(axis=0))


def test_empty_hair_round_trips():
    empty = StrandSet(points=np.zeros((0, 3), np.float32), offsets=np.zeros(1, np.int64))
    back = hf.decode(hf.encode(empty))
    assert back.strands.strand_count == 0 and back.strands.point_count == 0 and back.bbox[0].tolist() == [0, 0, 0]
