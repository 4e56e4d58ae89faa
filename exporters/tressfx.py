"""TressFX assets: ``.tfx`` (v3 and v4), ``.tfxproj`` and ``.tfxsim``.

Byte layouts are in DESIGN.md. Assets are Y-up and come back unchanged (the
Blender importer converts to Z-up). Follow hairs are generated as TressFX
does: each follow hair is its guide offset by a random vector in the guide's
root plane, the offset growing toward the tip by the tip separation factor.
"""
from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field, fields

import numpy as np

from ..addon.strands import HairError, StrandSet, concatenate

V3_HEADER = 296
V4_HEADER = 160


@dataclass
class TfxAsset:
    """One .tfx file: uniform guide strands plus what the header carried."""

    strands: StrandSet
    version: int
    arrays: list[str]


def _array(data: bytes, path: str, what: str, offset: int, dtype: str, count: int) -> np.ndarray:
    nbytes = np.dtype(dtype).itemsize * count
    if offset + nbytes > len(data):
        raise HairError(f"file is truncated: {what} needs {nbytes} bytes at offset {offset}, "
                        f"the file has {len(data)}", path)
    return np.frombuffer(data, dtype=dtype, count=count, offset=offset)


def decode_tfx(data: bytes, path: str = "<bytes>") -> TfxAsset:
    if len(data) < 16:
        raise HairError(f"not a .tfx file ({len(data)} bytes)", path)
    version = struct.unpack_from("<f", data)[0]
    if version == 3.0:
        return _decode_v3(data, path)
    if version == 4.0:
        return _decode_v4(data, path)
    raise HairError(f"not a .tfx file (version field {version!r}, expected 3.0 or 4.0)", path)


def _check_counts(strands: int, verts: int, path: str) -> None:
    if strands == 0:
        raise HairError("file holds no strands", path)
    if not 2 <= verts <= 64:
        raise HairError(f"{verts} vertices per strand; TressFX allows 2..64", path)


def _decode_v3(data: bytes, path: str) -> TfxAsset:
    if len(data) < V3_HEADER:
        raise HairError(f"file is truncated: {len(data)} bytes, the v3 header is {V3_HEADER}", path)
    n_strands, n_verts = struct.unpack_from("<II", data, 4)
    _check_counts(n_strands, n_verts, path)
    off_verts, off_thick, off_tex, off_color, off_guide, off_vtex = struct.unpack_from("<6I", data, 144)
    n_points = n_strands * n_verts
    points = _array(data, path, "vertices", off_verts, "<f4", n_points * 3).reshape(-1, 3)
    arrays = ["vertices"]
    extra = {}
    if off_thick:
        per_strand = _array(data, path, "thickness", off_thick, "<f4", n_strands)
        extra["thickness"] = np.repeat(per_strand, n_verts)
        arrays.append("thickness")
    if off_color:
        rgba = _array(data, path, "colour", off_color, "<f4", n_points * 4).reshape(-1, 4)
        extra["color"] = rgba[:, :3]
        arrays.append("color")
    if off_tex:
        arrays.append("strand_texcoord")
    if off_guide:
        arrays.append("guide_index")
    if off_vtex:
        extra["uv"] = _array(data, path, "vertex texcoord", off_vtex, "<f4", n_points * 2).reshape(-1, 2)
        arrays.append("vertex_texcoord")
    return TfxAsset(_strands(points, n_verts, path, extra), 3, arrays)


def _decode_v4(data: bytes, path: str) -> TfxAsset:
    if len(data) < V4_HEADER:
        raise HairError(f"file is truncated: {len(data)} bytes, the v4 header is {V4_HEADER}", path)
    n_strands, n_verts, off_pos, off_suv, off_vuv, off_thick, off_color = struct.unpack_from("<7I", data, 4)
    _check_counts(n_strands, n_verts, path)
    n_points = n_strands * n_verts
    points = _array(data, path, "vertex positions", off_pos, "<f4", n_points * 4).reshape(-1, 4)[:, :3]
    arrays = ["positions"]
    extra = {}
    if off_suv:
        arrays.append("strand_uv")
    if off_vuv:
        extra["uv"] = _array(data, path, "vertex uv", off_vuv, "<f4", n_points * 2).reshape(-1, 2)
        arrays.append("vertex_uv")
    if off_thick:
        extra["thickness"] = np.repeat(_array(data, path, "thickness", off_thick, "<f4", n_strands), n_verts)
        arrays.append("thickness")
    if off_color:
        extra["color"] = _array(data, path, "colour", off_color, "<f4", n_points * 4).reshape(-1, 4)[:, :3]
        arrays.append("color")
    return TfxAsset(_strands(points, n_verts, path, extra), 4, arrays)


def _strands(points: np.ndarray, n_verts: int, path: str, extra: dict) -> StrandSet:
    strands = StrandSet.from_counts(points, n_verts, name=os.path.splitext(os.path.basename(path))[0], **extra)
    try:
        return strands.validate()
    except HairError as exc:
        raise HairError(exc.message, path) from None


def read_tfx(path: str) -> TfxAsset:
    return decode_tfx(_read_bytes(path), path)


def _read_bytes(path: str) -> bytes:
    try:
        with open(path, "rb") as handle:
            return handle.read()
    except OSError as exc:
        raise HairError(f"cannot read ({exc.strerror})", path) from exc


def generate_follow_hairs(guides: StrandSet, follow: int, radius: float, tip_separation: float,
                          seed: int = 0) -> StrandSet:
    """Guides plus ``follow`` follow hairs each, interleaved guide-first.

    Each follow hair gets one random offset in the disc of ``radius`` in its
    guide's root plane (perpendicular to the first segment); point k of n is
    moved by offset × (1 + tip_separation × k / (n − 1)).
    """
    if follow <= 0:
        return guides
    counts = guides.points_per_strand
    n_verts = int(counts[0])
    if not (counts == n_verts).all():
        raise HairError("follow hairs need guides with one vertex count")
    g = guides.points.reshape(guides.strand_count, n_verts, 3).astype(np.float64)
    root_dir = g[:, 1] - g[:, 0]
    root_dir /= np.maximum(np.linalg.norm(root_dir, axis=1, keepdims=True), 1e-12)
    helper = np.where(np.abs(root_dir[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(root_dir, helper)
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
    v = np.cross(root_dir, u)
    rng = np.random.default_rng(seed)
    r = radius * np.sqrt(rng.random((guides.strand_count, follow)))
    a = rng.random((guides.strand_count, follow)) * (2.0 * np.pi)
    offset = (r * np.cos(a))[..., None] * u[:, None] + (r * np.sin(a))[..., None] * v[:, None]
    grow = 1.0 + tip_separation * np.linspace(0.0, 1.0, n_verts)
    follows = g[:, None, :, :] + offset[:, :, None, :] * grow[None, None, :, None]
    allp = np.concatenate([g[:, None], follows], axis=1).reshape(-1, 3)
    extra = {}
    for key in ("thickness", "color", "transparency", "uv"):
        value = getattr(guides, key)
        if value is not None:
            per = value.reshape((guides.strand_count, 1, n_verts) + value.shape[1:])
            extra[key] = np.broadcast_to(per, (guides.strand_count, follow + 1, n_verts) + value.shape[1:]) \
                .reshape((-1,) + value.shape[1:])
    return StrandSet.from_counts(allp, n_verts, name=guides.name, **extra)


@dataclass
class TfxProjGroup:
    tfx: str
    follow: int
    follow_radius: float
    tip_separation: float
    tfxsim: str = ""
    name: str = ""


@dataclass
class TfxProject:
    path: str
    groups: list[TfxProjGroup]
    settings: dict = field(default_factory=dict)
    collision_spheres: list[tuple] = field(default_factory=list)


def parse_tfxproj(path: str) -> TfxProject:
    text = _read_bytes(path).decode("utf-8", "replace")
    groups, settings, spheres = [], {}, []
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if parts[0].lower().endswith(".tfx"):
            try:
                groups.append(TfxProjGroup(parts[0], int(parts[1]), float(parts[2]), float(parts[3]),
                                           parts[4] if len(parts) > 4 else "",
                                           " ".join(parts[5:]) or os.path.splitext(parts[0])[0]))
            except (IndexError, ValueError):
                raise HairError(f"line {lineno}: a .tfx line needs 'file follow radius tip_separation'",
                                path) from None
        elif parts[0] == "collision_sphere" and len(parts) == 5:
            spheres.append(tuple(float(x) for x in parts[1:]))
        elif len(parts) >= 2:
            settings[parts[0]] = " ".join(parts[1:])
    if not groups:
        raise HairError("project lists no .tfx files", path)
    return TfxProject(path, groups, settings, spheres)


def read_tfxproj(path: str, follow: int | None = None, seed: int = 0) -> list[StrandSet]:
    """One StrandSet per group, follow hairs generated (``follow`` overrides
    every group's count; 0 gives guides only). Group i uses seed + i."""
    project = parse_tfxproj(path)
    folder = os.path.dirname(os.path.abspath(path))
    out = []
    for i, group in enumerate(project.groups):
        guides = read_tfx(os.path.join(folder, group.tfx)).strands
        count = group.follow if follow is None else follow
        strands = generate_follow_hairs(guides, count, group.follow_radius, group.tip_separation, seed + i)
        strands.name = group.name
        out.append(strands)
    return out


def read_any(path: str, follow: int | None = None, seed: int = 0) -> list[StrandSet]:
    """.tfx or .tfxproj as a list of StrandSets (one per group)."""
    if path.lower().endswith(".tfxproj"):
        return read_tfxproj(path, follow, seed)
    return [read_tfx(path).strands]


def merged(path: str, follow: int | None = None, seed: int = 0) -> StrandSet:
    sets = read_any(path, follow, seed)
    return sets[0] if len(sets) == 1 else concatenate(sets, name=os.path.splitext(os.path.basename(path))[0])


@dataclass
class SimSettings:
    """.tfxsim simulation parameters (names as in the file)."""

    damping: float = 0.1
    stiffnessForLocalShapeMatching: float = 0.5
    stiffnessForGlobalShapeMatching: float = 0.2
    globalShapeMatchingEffectiveRange: float = 0.3
    lengthConstraintIterations: int = 3
    localShapeMatchingIterations: int = 3
    gravityMagnitude: float = 9.82
    windMagnitude: float = 0.0


def read_tfxsim(path: str) -> SimSettings:
    text = _read_bytes(path).decode("utf-8", "replace")
    settings = SimSettings()
    known = {f.name: f.type for f in fields(SimSettings)}
    for lineno, raw in enumerate(text.splitlines(), 1):
        parts = raw.split("#", 1)[0].split()
        if len(parts) >= 2 and parts[0] in known:
            kind = int if getattr(settings, parts[0]).__class__ is int else float
            try:
                setattr(settings, parts[0], kind(float(parts[1])))
            except ValueError:
                raise HairError(f"line {lineno}: {parts[0]} needs a number, got {parts[1]!r}", path) from None
    return settings
