"""TressFX assets: ``.tfx`` (v3 and v4), ``.tfxproj`` and ``.tfxsim``.

Byte layouts are in DESIGN.md. Assets are Y-up and come back unchanged (the
Blender importer converts to Z-up). A strand's UV (v4's strand UVs, v3's strand
texcoords) becomes the UV of each of its points where the file has no per-vertex
UVs; a v4 colour's alpha below 1 becomes transparency (1 − alpha). The writer is
tfx_write.py. Follow hairs are generated as TressFX
does: each follow hair is its guide offset by a random vector in the guide's
root plane, the offset growing toward the tip by the tip separation factor.

Project files travel between studios, so a ``.tfxproj`` naming a file outside
its own folder (an absolute path, a ``..``) is refused unless the caller allows
it; its numbers must be finite, and the follow hairs it asks for must fit the
point ceiling (safe_input) before any is generated.
"""
from __future__ import annotations

import os
import re
import struct
from dataclasses import dataclass, field, fields

import numpy as np

from ..files.safe_input import MAX_TEXT_BYTES, check_point_count, checked_values, read_file
from ..strands import HairError, StrandSet, concatenate
from .base import Format, Read, ReadOptions

V3_HEADER = 296
V4_HEADER = 160
UNITS_PER_METRE = 100.0  # TressFX assets are in centimetres (the importer scales them by 0.01)
VERSIONS = (3.0, 4.0)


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


def is_tfx(head: bytes) -> bool:
    """A .tfx file's first bytes: its f32 version field, 3.0 or 4.0."""
    return len(head) >= 4 and struct.unpack_from("<f", head)[0] in VERSIONS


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
    check_point_count(n_points, path)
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
        strand_uv = _array(data, path, "strand texcoord", off_tex, "<f4", n_strands * 2).reshape(-1, 2)
        extra["uv"] = np.repeat(strand_uv, n_verts, axis=0)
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
    check_point_count(n_points, path)
    points = _array(data, path, "vertex positions", off_pos, "<f4", n_points * 4).reshape(-1, 4)[:, :3]
    arrays = ["positions"]
    extra = {}
    if off_suv:
        strand_uv = _array(data, path, "strand uv", off_suv, "<f4", n_strands * 2).reshape(-1, 2)
        extra["uv"] = np.repeat(strand_uv, n_verts, axis=0)
        arrays.append("strand_uv")
    if off_vuv:
        extra["uv"] = _array(data, path, "vertex uv", off_vuv, "<f4", n_points * 2).reshape(-1, 2)
        arrays.append("vertex_uv")
    if off_thick:
        extra["thickness"] = np.repeat(_array(data, path, "thickness", off_thick, "<f4", n_strands), n_verts)
        arrays.append("thickness")
    if off_color:
        rgba = _array(data, path, "colour", off_color, "<f4", n_points * 4).reshape(-1, 4)
        extra["color"] = rgba[:, :3]
        if (rgba[:, 3] != 1.0).any():
            extra["transparency"] = 1.0 - rgba[:, 3]
        arrays.append("color")
    return TfxAsset(_strands(points, n_verts, path, extra), 4, arrays)


def _strands(points: np.ndarray, n_verts: int, path: str, extra: dict) -> StrandSet:
    strands = StrandSet.from_counts(points, n_verts, name=os.path.splitext(os.path.basename(path))[0], **extra)
    try:
        strands.validate()
    except HairError as exc:
        raise HairError(exc.message, path) from None
    return checked_values(strands, path)


def read_tfx(path: str) -> TfxAsset:
    return decode_tfx(read_file(path), path)


def generate_follow_hairs(guides: StrandSet, follow: int, radius: float, tip_separation: float,
                          seed: int = 0) -> StrandSet:
    """Guides plus ``follow`` follow hairs each, interleaved guide-first.

    Each follow hair gets one random offset in the disc of ``radius`` in its
    guide's root plane (perpendicular to the first segment); point k of n is
    moved by offset × (1 + tip_separation × k / (n − 1)). The result is built
    in place, one follow hair per guide at a time: no temporaries of its size.
    """
    if follow <= 0 or not guides.strand_count:
        return guides
    if seed < 0:
        raise HairError(f"the seed must be 0 or more, got {seed}")
    counts = guides.points_per_strand
    n_verts = int(counts[0])
    if not (counts == n_verts).all():
        raise HairError("follow hairs need guides with one vertex count")
    n_guides = guides.strand_count
    g = guides.points.reshape(n_guides, n_verts, 3).astype(np.float64)
    root_dir = g[:, 1] - g[:, 0]
    root_dir /= np.maximum(np.linalg.norm(root_dir, axis=1, keepdims=True), 1e-12)
    helper = np.where(np.abs(root_dir[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(root_dir, helper)
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-12)
    v = np.cross(root_dir, u)
    rng = np.random.default_rng(seed)
    r = radius * np.sqrt(rng.random((n_guides, follow)))
    a = rng.random((n_guides, follow)) * (2.0 * np.pi)
    grow = 1.0 + tip_separation * np.linspace(0.0, 1.0, n_verts)
    allp = np.empty((n_guides, follow + 1, n_verts, 3), np.float32)
    allp[:, 0] = guides.points.reshape(n_guides, n_verts, 3)
    for k in range(follow):
        offset = (r[:, k, None] * np.cos(a[:, k, None])) * u + (r[:, k, None] * np.sin(a[:, k, None])) * v
        allp[:, k + 1] = g + offset[:, None, :] * grow[None, :, None]
    extra = {}
    for key in ("thickness", "color", "transparency", "uv"):
        value = getattr(guides, key)
        if value is not None:
            per = value.reshape((n_guides, 1, n_verts) + value.shape[1:])
            extra[key] = np.broadcast_to(per, (n_guides, follow + 1, n_verts) + value.shape[1:]) \
                .reshape((-1,) + value.shape[1:])
    return StrandSet.from_counts(allp.reshape(-1, 3), n_verts, name=guides.name, **extra)


@dataclass
class TfxProjGroup:
    tfx: str
    follow: int
    follow_radius: float
    tip_separation: float
    tfxsim: str = ""
    name: str = ""
    line: int = 0


@dataclass
class TfxProject:
    path: str
    groups: list[TfxProjGroup]
    settings: dict = field(default_factory=dict)
    collision_spheres: list[tuple] = field(default_factory=list)
    sphere_lines: list[int] = field(default_factory=list)     # the line of each collision sphere


def _finite(text: str, lineno: int, what: str, path: str, minimum: float | None = None) -> float:
    value = float(text)
    if not np.isfinite(value) or (minimum is not None and value < minimum):
        bound = "finite" if minimum is None else f"finite and >= {minimum:g}"
        raise HairError(f"line {lineno}: {what} must be {bound}, got {text}", path)
    return value


def parse_tfxproj(path: str) -> TfxProject:
    text = read_file(path, MAX_TEXT_BYTES).decode("utf-8", "replace")
    groups, settings, spheres, sphere_lines = [], {}, [], []
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if parts[0].lower().endswith(".tfx"):
            try:
                follow = int(parts[1])
                radius = _finite(parts[2], lineno, "the follow radius", path, 0.0)
                tip = _finite(parts[3], lineno, "the tip separation factor", path, 0.0)
            except HairError:
                raise
            except (IndexError, ValueError):
                raise HairError(f"line {lineno}: a .tfx line needs 'file follow radius tip_separation'",
                                path) from None
            if follow < 0:
                raise HairError(f"line {lineno}: follow hairs per guide must be 0 or more, got {follow}", path)
            groups.append(TfxProjGroup(parts[0], follow, radius, tip, parts[4] if len(parts) > 4 else "",
                                       " ".join(parts[5:]) or os.path.splitext(parts[0])[0], lineno))
        elif parts[0] == "collision_sphere" and len(parts) == 5:
            try:
                spheres.append(tuple(_finite(x, lineno, "a collision sphere", path) for x in parts[1:]))
                sphere_lines.append(lineno)
            except HairError:
                raise
            except ValueError:
                raise HairError(f"line {lineno}: a collision sphere needs four numbers", path) from None
        elif len(parts) >= 2:
            settings[parts[0]] = " ".join(parts[1:])
    if not groups:
        raise HairError("project lists no .tfx files", path)
    return TfxProject(path, groups, settings, spheres, sphere_lines)


def inside_folder(name: str) -> bool:
    """A name a project gives that stays in the project's folder: relative, no '..',
    in either slash (a project written on Windows means the same there)."""
    if os.path.isabs(name) or re.match(r"[A-Za-z]:|[\\/]", name):
        return False
    return ".." not in re.split(r"[\\/]+", name)


def read_tfxproj(path: str, follow: int | None = None, seed: int = 0,
                 allow_outside: bool = False) -> list[StrandSet]:
    """One StrandSet per group, follow hairs generated (``follow`` overrides
    every group's count; 0 gives guides only). Group i uses seed + i. Each
    set's ``meta['source']`` is the .tfx it came from."""
    project = parse_tfxproj(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not allow_outside:
        for group in project.groups:
            for name in filter(None, (group.tfx, group.tfxsim)):
                if not inside_folder(name):
                    raise HairError(f"line {group.line}: {name!r} is outside the project's folder; project "
                                    f"files travel between studios, so this is refused unless allowed "
                                    f"(--allow-outside)", path)
    out, total = [], 0
    for i, group in enumerate(project.groups):
        source = os.path.join(folder, group.tfx)
        guides = read_tfx(source).strands
        count = group.follow if follow is None else follow
        total += guides.point_count * (max(count, 0) + 1)
        check_point_count(total, path, f"the project with {count} follow hairs per guide")
        strands = generate_follow_hairs(guides, count, group.follow_radius, group.tip_separation, seed + i)
        try:
            strands.validate()
        except HairError as exc:
            raise HairError(f"line {group.line}: follow hairs of {group.tfx}: {exc.message}", path) from None
        strands.name = group.name
        strands.meta["source"] = source
        out.append(strands)
    return out


def read_any(path: str, follow: int | None = None, seed: int = 0, allow_outside: bool = False) -> list[StrandSet]:
    """.tfx or .tfxproj as a list of StrandSets (one per group)."""
    if path.lower().endswith(".tfxproj"):
        return read_tfxproj(path, follow, seed, allow_outside)
    return [read_tfx(path).strands]


def merged(path: str, follow: int | None = None, seed: int = 0, allow_outside: bool = False) -> StrandSet:
    sets = read_any(path, follow, seed, allow_outside)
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
    text = read_file(path, MAX_TEXT_BYTES).decode("utf-8", "replace")
    settings = SimSettings()
    known = {f.name: f.type for f in fields(SimSettings)}
    for lineno, raw in enumerate(text.splitlines(), 1):
        parts = raw.split("#", 1)[0].split()
        if len(parts) >= 2 and parts[0] in known:
            whole = getattr(settings, parts[0]).__class__ is int
            try:
                value = _finite(parts[1], lineno, parts[0], path)
            except HairError:
                raise
            except ValueError:
                raise HairError(f"line {lineno}: {parts[0]} needs a number, got {parts[1]!r}", path) from None
            if whole and value != int(value):
                raise HairError(f"line {lineno}: {parts[0]} needs a whole number, got {parts[1]}", path)
            setattr(settings, parts[0], int(value) if whole else value)
    return settings


def read_tfx_format(path: str, options: ReadOptions) -> Read:
    """The registry's reader of .tfx files (its Format is in tfx_export.py, beside the writer)."""
    asset = read_tfx(path)
    return Read([asset.strands], {"format": f"tfx{asset.version}", "arrays": asset.arrays})


def _read_tfxproj_format(path: str, options: ReadOptions) -> Read:
    sets = read_tfxproj(path, options.follow, options.seed or 0, options.allow_outside)
    return Read(sets, {"format": "tfxproj", "arrays": ["vertices"], "groups": [s.name for s in sets]}, grouped=True)


TFXPROJ = Format("tfxproj", "TressFX project", (".tfxproj",), detect=None, read=_read_tfxproj_format, up="Y",
                 units_per_metre=UNITS_PER_METRE, options=("follow", "seed", "allow_outside"))
