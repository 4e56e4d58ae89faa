"""Simulation groups from hair files: a .tfxproj gives one group per .tfx with its .tfxsim
(the project's iteration lines over it) and its follow hairs, and the collision spheres; a
.tfx or .hair file is one group of guides with the default parameters."""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ...exporters import tressfx
from ..strands import StrandSet
from .params import SimParams, colliders_from_spheres, from_tfxsim
from .simulation import SimGroup, group_from_interleaved


@dataclass
class SimAsset:
    groups: list
    colliders: list
    up: tuple                  # the asset's up axis
    pivot: tuple               # the head's centre: the spheres' centre, else the roots'


def tfxproj_asset(path: str, follow: int | None, seed: int, allow_outside: bool, base: SimParams) -> SimAsset:
    project = tressfx.parse_tfxproj(path)
    folder = os.path.dirname(os.path.abspath(path))
    sets = tressfx.read_tfxproj(path, follow, seed, allow_outside)
    groups = []
    for group, strands in zip(project.groups, sets):
        sim = tressfx.read_tfxsim(os.path.join(folder, group.tfxsim)) if group.tfxsim else tressfx.SimSettings()
        params = from_tfxsim(sim, base, project.settings)
        count = group.follow if follow is None else follow
        groups.append(group_from_interleaved(group.name, strands, count, params))
    colliders = colliders_from_spheres(project.collision_spheres)
    return SimAsset(groups, colliders, (0.0, 1.0, 0.0), pivot_of(groups, colliders))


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
