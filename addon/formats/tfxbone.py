"""TressFX ``.tfxbone``: each guide strand's root bound to a skeleton, as TressFX 4.1's
loader (``TressFXAsset::LoadBoneData``) and AMD's Maya exporter lay it out.

No header: i32 bone count; per bone an i32 index, an i32 name length counting its NUL
(TressFX reads names into 128 bytes) and the name; i32 strand count; per strand an i32
index and four (i32 bone index, f32 weight) pairs. The loader asserts a non-zero first
weight and a positive sum, so both are checked before anything is written.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from ..files.safe_input import read_file
from ..strands import HairError

INFLUENCES = 4
MAX_NAME_BYTES = 128          # with the NUL
RECORD = np.dtype([("strand", "<i4"), ("pairs", [("bone", "<i4"), ("weight", "<f4")], (INFLUENCES,))])


@dataclass
class BoneBinding:
    """Bone names and, per strand, four bone indices into them with their weights."""

    names: list
    bones: np.ndarray      # (S, 4) int32
    weights: np.ndarray    # (S, 4) float32

    def check(self) -> "BoneBinding":
        bones = np.asarray(self.bones)
        weights = np.asarray(self.weights)
        if bones.ndim != 2 or bones.shape[1] != INFLUENCES or weights.shape != bones.shape:
            raise HairError(f"bone indices {bones.shape} and weights {weights.shape} must both be (strands, 4)")
        for name in self.names:
            size = len(name.encode("utf-8")) + 1
            if "\0" in name or size > MAX_NAME_BYTES:
                raise HairError(f"bone name {name!r}: TressFX reads names of at most {MAX_NAME_BYTES - 1} "
                                f"bytes without NUL characters")
        if len(bones) and (bones.min() < 0 or bones.max() >= len(self.names)):
            raise HairError(f"a bone index is outside the {len(self.names)} bones named")
        bad = np.flatnonzero(~np.isfinite(weights).all(axis=1) | (weights[:, 0] <= 0.0) | (weights < 0.0).any(axis=1))
        if len(bad):
            raise HairError(f"strand {int(bad[0])}'s bone weights {weights[bad[0]].tolist()} are not finite, "
                            f"non-negative with a positive first weight, as TressFX requires "
                            f"({len(bad)} such strand(s))")
        return self


def encode_tfxbone(binding: BoneBinding) -> bytes:
    binding.check()
    parts = [struct.pack("<i", len(binding.names))]
    for index, name in enumerate(binding.names):
        raw = name.encode("utf-8") + b"\0"
        parts.append(struct.pack("<ii", index, len(raw)) + raw)
    records = np.empty(len(binding.bones), RECORD)
    records["strand"] = np.arange(len(records))
    records["pairs"]["bone"] = binding.bones
    records["pairs"]["weight"] = binding.weights
    parts.append(struct.pack("<i", len(records)))
    parts.append(records.tobytes())
    return b"".join(parts)


def decode_tfxbone(data: bytes, path: str = "<bytes>") -> BoneBinding:
    """Every count is held against the bytes there are before it is used."""
    at, names = 4, []
    if len(data) < 4:
        raise HairError(f"file is truncated: {len(data)} bytes, a .tfxbone starts with a 4-byte bone count", path)
    (count,) = struct.unpack_from("<i", data)
    if count < 0 or 8 * count > len(data):
        raise HairError(f"bone count {count} does not fit the file's {len(data)} bytes", path)
    for i in range(count):
        if at + 8 > len(data):
            raise HairError(f"file is truncated in bone {i}'s record at offset {at}", path)
        _, size = struct.unpack_from("<ii", data, at)
        if not 1 <= size <= MAX_NAME_BYTES or at + 8 + size > len(data):
            raise HairError(f"bone {i}: name length {size} at offset {at + 4} is not 1..{MAX_NAME_BYTES} "
                            f"or runs past the end", path)
        names.append(data[at + 8:at + 8 + size].split(b"\0", 1)[0].decode("utf-8", "replace"))
        at += 8 + size
    if at + 4 > len(data):
        raise HairError(f"file is truncated: no strand count at offset {at}", path)
    (strands,) = struct.unpack_from("<i", data, at)
    if strands < 0 or at + 4 + strands * RECORD.itemsize > len(data):
        raise HairError(f"strand count {strands} at offset {at} needs {max(strands, 0) * RECORD.itemsize} bytes, "
                        f"{len(data) - at - 4} are left", path)
    records = np.frombuffer(data, RECORD, count=strands, offset=at + 4)
    return BoneBinding(names, records["pairs"]["bone"].copy(), records["pairs"]["weight"].copy())


def read_tfxbone(path: str) -> BoneBinding:
    return decode_tfxbone(read_file(path), path)
