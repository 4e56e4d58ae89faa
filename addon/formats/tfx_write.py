"""TressFX 4 ``.tfx`` and ``.tfxproj`` out, as TressFX 4.1's loader reads them.

The v4 header (160 bytes): f32 version 4.0, u32 strands, u32 vertices per strand, u32
byte offsets of the vertex positions (f32×4), strand UVs (f32×2 per strand), vertex UVs
(f32×2), strand thickness (f32 per strand) and vertex colour (f32×4), 0 for an array
left out, u32 reserved[32]. TressFX's loader reads only the positions and the strand UVs,
the latter at their offset whatever it is (0 would read the header as UVs), so the
strand UVs are always written: the hair's root UVs, zeros where it has none. Position w
is the inverse mass: 0 for each strand's first two vertices (the simulation pins them),
1 elsewhere. Thickness (the root diameter) and colour (alpha = 1 − transparency) are
written where the hair has them, for engines other than TressFX's sample; vertex UVs
only where a strand's UV changes along it. Arrays start on 8-byte boundaries. The
strand count is not padded: the loader repeats the last strand up to a multiple of 64.
"""
from __future__ import annotations

import os
import re
import struct

import numpy as np

from ..resample import check_vertex_count
from ..strands import HairError, StrandSet
from .tressfx import V4_HEADER, TfxProjGroup

PINNED_VERTICES = 2


def _aligned(offset: int) -> int:
    return -(-offset // 8) * 8


def tfx_layout(strands: StrandSet) -> list:
    """The header and the arrays of a v4 ``.tfx``, as buffers in file order (zero padding between)."""
    strands.validate()
    if not strands.strand_count:
        raise HairError("no strands to write; a .tfx needs at least one")
    counts = strands.points_per_strand
    n = int(counts[0])
    if not (counts == n).all():
        raise HairError(f"every strand of a .tfx has one vertex count; these have {int(counts.min())} to "
                        f"{int(counts.max())} (resample them first)")
    check_vertex_count(n, "vertices per strand")
    s = strands.strand_count
    uv = strands.uv.reshape(s, n, 2) if strands.uv is not None else None
    arrays = [Positions(strands.points, n),
              np.ascontiguousarray(uv[:, 0], "<f4") if uv is not None else np.zeros((s, 2), "<f4")]
    varying_uv = uv is not None and bool((uv != uv[:, :1]).any())
    arrays.append(np.ascontiguousarray(uv, "<f4") if varying_uv else None)
    arrays.append(np.ascontiguousarray(strands.thickness.reshape(s, n)[:, 0], "<f4")
                  if strands.thickness is not None else None)
    arrays.append(_colour(strands) if strands.color is not None else None)
    return _with_header(s, n, arrays)


class Positions:
    """The float4 positions (w the inverse mass), made a block of strands at a time in one
    8 MB buffer that is reused: the bear's whole 62 MB array cost its page faults and a
    second trip through memory before the file got it (bench_io (d): 2.2x the .hair export,
    1.5-1.8x this way). Iterate, writing each piece before taking the next."""

    BLOCK_ROWS = 1 << 19

    def __init__(self, points: np.ndarray, n: int):
        self.points, self.n = points, n
        self.nbytes = len(points) * 16

    def __len__(self) -> int:
        return self.nbytes

    def __iter__(self):
        rows = max(self.n, self.BLOCK_ROWS // self.n * self.n)
        block = np.empty((rows // self.n, self.n, 4), "<f4")
        block[..., 3] = 1.0
        block[:, :PINNED_VERTICES, 3] = 0.0
        flat = block.reshape(-1, 4)
        # xyz moved as one 12-byte item per row: a third of the time of numpy's strided float copy
        xyz = np.ndarray((rows,), "V12", buffer=flat, strides=(16,))
        source = np.ascontiguousarray(self.points, "<f4").view("V12").reshape(-1)
        for a in range(0, len(source), rows):
            b = min(len(source), a + rows)
            np.copyto(xyz[:b - a], source[a:b])
            yield memoryview(flat[:b - a]).cast("B")


def pieces(part):
    """A layout part as the buffers to write, in order."""
    return part if isinstance(part, Positions) else (part,)


def _colour(strands: StrandSet) -> np.ndarray:
    rgba = np.empty((strands.point_count, 4), "<f4")
    rgba[:, :3] = strands.color
    rgba[:, 3] = 1.0 if strands.transparency is None else 1.0 - strands.transparency
    return rgba


def _with_header(s: int, n: int, arrays: list) -> list:
    """Header + arrays (positions, strand UV, vertex UV, thickness, colour; None: left out)."""
    offsets, parts, at = [], [], V4_HEADER
    for array in arrays:
        if array is None:
            offsets.append(0)
            continue
        start = _aligned(at)
        if start > at:
            parts.append(bytes(start - at))
        offsets.append(start)
        parts.append(array if isinstance(array, Positions) else memoryview(array.reshape(-1)).cast("B"))
        at = start + array.nbytes
    header = struct.pack("<f7I", 4.0, s, n, *offsets) + bytes(4 * 32)
    return [header] + parts


def encode_tfx(strands: StrandSet) -> bytes:
    return b"".join(bytes(piece) for part in tfx_layout(strands) for piece in pieces(part))


def encode_tfxproj(groups: list[TfxProjGroup], project_name: str = "") -> bytes:
    """A ``.tfxproj`` naming each group's ``.tfx`` (relative to the project) with its follow
    hairs per guide, follow radius and tip separation factor, as ``tressfx.parse_tfxproj``
    and TressFX's viewer read them: one whitespace-separated line per file, so a name with a
    space in it cannot be written."""
    lines = ["# TressFX project written by Hair Preview", ""]
    if project_name:
        lines += [f"project_name {_one_word(project_name, 'project name')}", ""]
    lines.append("# tfx file, follow hairs per guide, follow radius, tip separation factor[, tfxsim, section name]")
    for group in groups:
        if group.follow < 0 or not (np.isfinite(group.follow_radius) and group.follow_radius >= 0.0) \
                or not (np.isfinite(group.tip_separation) and group.tip_separation >= 0.0):
            raise HairError(f"follow hairs of {group.tfx!r}: counts and sizes must be finite and >= 0")
        fields = [_one_word(group.tfx, "the .tfx name"), str(int(group.follow)), repr(float(group.follow_radius)),
                  repr(float(group.tip_separation))]
        if group.tfxsim:
            fields.append(_one_word(group.tfxsim, "the .tfxsim name"))
            if group.name:
                fields.append(group.name)
        lines.append(" ".join(fields))
    return ("\n".join(lines) + "\n").encode("utf-8")


def _one_word(text: str, what: str) -> str:
    if not text or re.search(r"\s|#", text):
        raise HairError(f"{what} {text!r} holds a space or '#', which a .tfxproj line cannot carry")
    return text


def project_path(tfx_path: str) -> str:
    """The ``.tfxproj`` written beside a ``.tfx``: the same name, the other extension."""
    return os.path.splitext(tfx_path)[0] + ".tfxproj"
