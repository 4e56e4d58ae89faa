"""Simulation groups from hair files: a .tfxproj gives one group per .tfx with its .tfxsim
(the project's iteration lines over it) and its follow hairs, and the collision spheres; a
.tfx or .hair file is one group of guides with the default parameters."""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from ..formats import tressfx
from ..strands import HairError, StrandSet
from .params import MAX_COORDINATE, SimError, SimParams, colliders_from_spheres, from_tfxsim, with_project_settings
from .simulation import SimGroup, group_from_interleaved


@dataclass
class SimAsset:
    groups: list
    colliders: list
    up: tuple                  # the asset's up axis
    pivot: tuple               # the head's centre: the spheres' centre, else the roots'
    sources: list = field(default_factory=list)    # every file read (outputs must be none of them)


def tfxproj_asset(path: str, follow: int | None, seed: int, allow_outside: bool, base: SimParams) -> SimAsset:
    project = tressfx.parse_tfxproj(path)
    check_spheres(project)
    folder = os.path.dirname(os.path.abspath(path))
    sets = tressfx.read_tfxproj(path, follow, seed, allow_outside)
    groups, sources = [], [path] + [s.meta["source"] for s in sets if "source" in s.meta]
    for group, strands in zip(project.groups, sets):
        sim_path = os.path.join(folder, group.tfxsim)
        sim = tressfx.read_tfxsim(sim_path) if group.tfxsim else tressfx.SimSettings()
        if group.tfxsim:
            sources.append(sim_path)
        try:
            params = from_tfxsim(sim, base)
        except SimError as exc:
            raise HairError(str(exc), sim_path) from None
        try:
            params = with_project_settings(params, project.settings)
        except SimError as exc:
            raise HairError(f"the project's {exc}", path) from None
        count = group.follow if follow is None else follow
        groups.append(group_from_interleaved(group.name, strands, count, params))
    colliders = colliders_from_spheres(project.collision_spheres)
    return SimAsset(groups, colliders, (0.0, 1.0, 0.0), pivot_of(groups, colliders), sources)


def check_spheres(project) -> None:
    """Refuse a collision sphere the float32 solver cannot hold: a centre coordinate or a
    radius beyond MAX_COORDINATE scene units, a negative radius; the error names its line."""
    for (x, y, z, r), line in zip(project.collision_spheres, project.sphere_lines):
        if max(abs(x), abs(y), abs(z)) > MAX_COORDINATE or not 0.0 <= r <= MAX_COORDINATE:
            raise HairError(f"line {line}: a collision sphere needs its centre within +-{MAX_COORDINATE:g} and "
                            f"a radius in 0..{MAX_COORDINATE:g} scene units, got {x:g} {y:g} {z:g} {r:g}",
                            project.path)


def strands_asset(strands: StrandSet, base: SimParams, up: tuple) -> SimAsset:
    groups = [SimGroup(strands.name or "hair", strands, base)]
    return SimAsset(groups, [], up, pivot_of(groups, []))


def pivot_of(groups: list, colliders: list) -> tuple:
    if colliders:
        return tuple(np.mean([c.a for c in colliders], axis=0).tolist())
    roots = np.concatenate([g.guides.points[g.guides.offsets[:-1]] for g in groups])
    return tuple(roots.mean(axis=0).astype(np.float64).tolist())


def combined(asset: SimAsset, points: list) -> StrandSet:
    """One StrandSet of every group's points (guides with their follow hairs), for rendering
    and export."""
    parts = []
    for g, p in zip(asset.groups, points):
        n = g.guides.points_per_strand
        counts = np.repeat(n, g.follow + 1) if g.follow else n
        parts.append(StrandSet.from_counts(np.asarray(p, np.float32), counts))
    if len(parts) == 1:
        return parts[0]
    from ..strands import concatenate
    return concatenate(parts)
