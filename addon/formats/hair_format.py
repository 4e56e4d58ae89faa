"""Cem Yuksel ``.hair`` files, classic and with the vkhr extension.

Layout (little-endian, 128-byte header): "HAIR", u32 strands, u32 points,
u32 bits, u32 default segments, f32 default thickness, f32 default
transparency, f32[3] default colour, char[88] info. Arrays follow in bit
order. vkhr extension: bit5 tangents, bit6 segment indices (u32 pairs),
bit7 bounding box (info shrinks to 64 bytes + f32[3] min + f32[3] max).
Bit 5 also means per-point UVs (f32×2) in LuxCore's copy of the format; the
reader tells them apart by the bytes left after the colour array.
"""
from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field

import numpy as np

from ..files.atomic_write import atomic_open
from ..files.safe_input import check_point_count, checked_values, read_file
from ..strands import DEFAULT_STRAND_DIAMETER, HairError, StrandSet
from .base import Format, Read, ReadOptions, WriteOptions

MAGIC = b"HAIR"
HEADER_SIZE = 128
HEADER = struct.Struct("<4sIIIIff3f")  # 40 bytes, then the info field
INFO_SIZE = 88
EXTENDED_INFO_SIZE = 64
MAX_SEGMENTS = 0xFFFF
# The header's diameter for hair without thickness of its own: the one the preview draws such
# hair with (metres), not the format's customary 1.0, which a renderer honouring the header
# would draw as a 1-unit strand.
DEFAULT_THICKNESS = DEFAULT_STRAND_DIAMETER

BIT_SEGMENTS, BIT_POINTS, BIT_THICKNESS, BIT_TRANSPARENCY, BIT_COLOR = 1, 2, 4, 8, 16
BIT_TANGENTS, BIT_INDICES, BIT_BBOX = 32, 64, 128
CLASSIC_BITS = 0x1F

ARRAY_NAMES = {BIT_SEGMENTS: "segments", BIT_POINTS: "points", BIT_THICKNESS: "thickness",
               BIT_TRANSPARENCY: "transparency", BIT_COLOR: "color", BIT_TANGENTS: "tangents",
               BIT_INDICES: "indices", BIT_BBOX: "bbox"}


@dataclass
class HairFile:
    """What a .hair file held: the strands plus what the header said."""

    strands: StrandSet
    bits: int
    arrays: list[str]
    info: str = ""
    bbox: tuple | None = None
    indices: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def format(self) -> str:
        return "hair-extended" if self.bits & ~CLASSIC_BITS else "hair"


def _uniform(values: np.ndarray) -> bool:
    """One value for every point. Rows are compared with the first in pieces
    growing 16-fold: hair that varies shows it in its first rows, and only
    uniform hair, whose array is then left out, is read whole."""
    start, size = 0, 64
    while start < len(values):
        if not (values[start:start + size] == values[0]).all():
            return False
        start, size = start + size, size * 16
    return True


def _f32(values: np.ndarray) -> memoryview:
    return memoryview(np.ascontiguousarray(values, dtype="<f4").reshape(-1)).cast("B")


def layout(strands: StrandSet, extended: bool = True, tangents: bool = False,
           indices: bool = False, info: str = "Hair Preview",
           default_thickness: float = DEFAULT_THICKNESS) -> list:
    """The header and the arrays of a .hair file, as buffers in file order.

    Arrays with one value for every point are left out and carried by the
    header default instead; so is the segments array when every strand has
    the same segment count. ``default_thickness`` is the header's diameter for
    hair without thickness of its own.
    """
    if not (np.isfinite(default_thickness) and default_thickness > 0.0):
        raise HairError(f"default thickness must be finite and > 0, got {default_thickness}")
    extents = strands.validated_extents()
    if extents.counts[1] - 1 > MAX_SEGMENTS:
        segs = strands.segments_per_strand
        bad = int(np.argmax(segs))
        raise HairError(f"strand {bad} has {int(segs[bad])} segments; .hair allows at most {MAX_SEGMENTS}")
    if not extended and (tangents or indices):
        raise HairError("tangents and indices need the extended format")
    bits = BIT_POINTS
    default_segments = int(strands.offsets[1]) - 1 if strands.strand_count else 0
    body = []
    if extents.counts[0] != extents.counts[1]:
        bits |= BIT_SEGMENTS
        body.append(memoryview(strands.segments_per_strand.astype("<u2")).cast("B"))
    body.append(_f32(strands.points))
    defaults = {"thickness": float(default_thickness), "transparency": 0.0, "color": (1.0, 1.0, 1.0)}
    for bit, key in ((BIT_THICKNESS, "thickness"), (BIT_TRANSPARENCY, "transparency"), (BIT_COLOR, "color")):
        values = getattr(strands, key)
        if values is None:
            continue
        if _uniform(values):
            if strands.point_count:
                defaults[key] = values[0].tolist()
        else:
            bits |= bit
            body.append(_f32(values))
    info_bytes = info.encode("utf-8")[: (EXTENDED_INFO_SIZE if extended else INFO_SIZE) - 1]
    if extended:
        if tangents:
            bits |= BIT_TANGENTS
            body.append(_f32(strands.tangents_or_computed()))
        if indices:
            bits |= BIT_INDICES
            body.append(memoryview(strands.segment_indices().astype("<u4")).cast("B"))
        bits |= BIT_BBOX
        box = np.concatenate([extents.lo, extents.hi]).astype("<f4").tobytes()
        info_field = info_bytes.ljust(EXTENDED_INFO_SIZE, b"\0") + box
    else:
        info_field = info_bytes.ljust(INFO_SIZE, b"\0")
    header = HEADER.pack(MAGIC, strands.strand_count, strands.point_count, bits, default_segments,
                         defaults["thickness"], defaults["transparency"], *defaults["color"]) + info_field
    return [header] + body


def encode(strands: StrandSet, **options) -> bytes:
    """The bytes of a .hair file (see ``layout`` for the options)."""
    return b"".join(bytes(part) for part in layout(strands, **options))


def write(path: str, strands: StrandSet, **options) -> int:
    """Write ``strands`` to ``path`` atomically; returns the bytes written.

    Buffers go straight from the arrays to the file: no joined copy.
    """
    parts = layout(strands, **options)
    with atomic_open(path) as handle:
        for part in parts:
            handle.write(part)
    return sum(len(part) for part in parts)


class _Cursor:
    def __init__(self, data: memoryview, path: str):
        self.data, self.pos, self.path = data, HEADER_SIZE, path

    def take(self, what: str, dtype: str, count: int, width: int = 1) -> np.ndarray:
        nbytes = np.dtype(dtype).itemsize * count * width
        if self.pos + nbytes > len(self.data):
            raise HairError(f"file is truncated: {what} array needs {nbytes} bytes at offset "
                            f"{self.pos}, only {len(self.data) - self.pos} left", self.path)
        out = np.frombuffer(self.data, dtype=dtype, count=count * width, offset=self.pos)
        self.pos += nbytes
        return out.reshape(count, width) if width > 1 else out

    @property
    def left(self) -> int:
        return len(self.data) - self.pos


def _read_bit5(cur: "_Cursor", bits: int, n_points: int, n_segments: int, arrays: dict, names: list,
               notes: list) -> None:
    """Bit 5's array, told apart by its size: vkhr tangents (12 bytes a point) or LuxCore UVs (8)."""
    index_bytes = 8 * n_segments if bits & BIT_INDICES else 0
    per_point = (cur.left - index_bytes) / n_points if n_points else 12
    if per_point == 12:
        arrays["tangents"] = cur.take("tangents", "<f4", n_points, 3)
        notes.append("bit 5 read as vkhr tangents (12 bytes per point)")
    elif per_point == 8:
        arrays["uv"] = cur.take("uv", "<f4", n_points, 2)
        names[names.index("tangents")] = "uv"
        notes.append("bit 5 read as LuxCore per-point UVs (8 bytes per point)")
    else:
        raise HairError(f"bit 5 is set but the {cur.left} bytes after the colour array fit neither "
                        f"tangents (12 per point) nor UVs (8 per point)", cur.path)


def decode(data: bytes, path: str = "<bytes>") -> HairFile:
    """Parse .hair bytes. Errors say what is wrong and at which offset."""
    if len(data) < HEADER_SIZE:
        if data[:4] != MAGIC[: len(data[:4])]:
            raise HairError("not a .hair file (wrong magic)", path)
        raise HairError(f"file is truncated: {len(data)} bytes, the header alone is {HEADER_SIZE}", path)
    magic, n_strands, n_points, bits, default_segs, d_thick, d_transp, *d_color = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise HairError(f"not a .hair file (magic {magic!r}, expected {MAGIC!r})", path)
    if not bits & BIT_POINTS:
        raise HairError("file has no points array (bit 1 clear)", path)
    cur = _Cursor(memoryview(data), path)
    notes = []
    # Every count is held against the bytes there are before anything is allocated for it.
    segs = cur.take("segments", "<u2", n_strands).astype(np.int64) if bits & BIT_SEGMENTS else None
    expected = int(segs.sum()) + n_strands if segs is not None else n_strands * (default_segs + 1)
    if expected != n_points:
        raise HairError(f"counts do not add up: segments give {expected} points, header says {n_points}", path)
    check_point_count(n_points, path)
    points = cur.take("points", "<f4", n_points, 3)
    if segs is None:
        segs = np.full(n_strands, default_segs, dtype=np.int64)
    arrays = {}
    arrays["thickness"] = (cur.take("thickness", "<f4", n_points) if bits & BIT_THICKNESS
                           else np.full(n_points, d_thick, np.float32))
    arrays["transparency"] = (cur.take("transparency", "<f4", n_points) if bits & BIT_TRANSPARENCY
                              else np.full(n_points, d_transp, np.float32))
    arrays["color"] = (cur.take("color", "<f4", n_points, 3) if bits & BIT_COLOR
                       else np.tile(np.asarray(d_color, np.float32), (n_points, 1)))
    names = [ARRAY_NAMES[b] for b in ARRAY_NAMES if bits & b and b != BIT_BBOX]
    n_segments = n_points - n_strands
    if bits & BIT_TANGENTS:
        _read_bit5(cur, bits, n_points, n_segments, arrays, names, notes)
    indices = None
    if bits & BIT_INDICES:
        indices = cur.take("indices", "<u4", n_segments, 2)
        if len(indices) and indices.max() >= n_points:
            raise HairError(f"segment index {int(indices.max())} is past the last point ({n_points - 1})", path)
    bbox = None
    if bits & BIT_BBOX:
        box = np.frombuffer(data, "<f4", count=6, offset=40 + EXTENDED_INFO_SIZE)
        bbox = (box[:3].copy(), box[3:].copy())
        names.append("bbox")
        info_raw = data[40:40 + EXTENDED_INFO_SIZE]
    else:
        info_raw = data[40:40 + INFO_SIZE]
    if cur.left:
        notes.append(f"{cur.left} trailing bytes ignored")
    strands = StrandSet.from_counts(points, segs + 1, name=os.path.splitext(os.path.basename(path))[0],
                                    **{k: v for k, v in arrays.items()})
    try:
        strands.validate()
    except HairError as exc:
        raise HairError(exc.message, path) from None
    checked_values(strands, path)
    return HairFile(strands=strands, bits=bits, arrays=names,
                    info=info_raw.split(b"\0", 1)[0].decode("utf-8", "replace"),
                    bbox=bbox, indices=None if indices is None else indices.copy(), notes=notes)


def read(path: str) -> HairFile:
    return decode(read_file(path), path)


def _read_format(path: str, options: ReadOptions) -> Read:
    hf = read(path)
    return Read([hf.strands], {"format": hf.format, "arrays": hf.arrays, "notes": hf.notes})


def _write_format(path: str, strands: StrandSet, options: WriteOptions) -> int:
    return write(path, strands, extended=options.extended, tangents=options.tangents, info=options.info,
                 default_thickness=options.default_thickness)


FORMAT = Format("hair", "Cem Yuksel Hair", (".hair",), detect=lambda head: head[:4] == MAGIC,
                read=_read_format, write=_write_format)
