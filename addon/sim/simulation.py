"""A groom simulated frame by frame: groups of guides (each with its own parameters, as a
.tfxproj gives each .tfx its .tfxsim), their follow hairs, the scalp's pose per frame, a
backend (the GPU kernels or the numpy reference) and a cache of states, so that any frame can
be asked for: forward steps from the nearest cached frame at or before it, never backward.

Frame ``start`` is the rest pose (the simulation resets there); frame f > start is the state
after f - start steps of 1/fps seconds, each from the pose at f - 1 to the pose at f."""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..strands import StrandSet
from . import reference
from .collisions import FieldPose, collision_slack
from .frames import safe_normalize, transported
from .hair import FollowMap, SimHair, Targets
from .params import Collider, SimError, SimParams

CACHE_BYTES = 512 << 20      # states kept for scrubbing; past it every few frames are kept


@dataclass
class SimGroup:
    """Guides (rest pose, head space) with their parameters; ``follow`` follow hairs per guide,
    their rest points (G, follow, n, 3) when there are any."""

    name: str
    guides: StrandSet
    params: SimParams
    follow: int = 0
    follow_rest: Optional[np.ndarray] = None


@dataclass
class HeadPose:
    """Head space -> world (4x4); the Blender side may give the rest pose's world points
    directly (``points``, one array per group) when the scalp deforms the roots, and the
    capsules' world rows (``colliders`` (C, 8): ax ay az r0 bx by bz r1) and the collider
    meshes' fields where the meshes are (``fields``: collisions.FieldPose) when they move on
    their own rather than with the head (then ``Simulation.colliders`` / ``fields`` are not
    used). The colliders must be the same ones, in the same order, every frame."""

    matrix: np.ndarray
    points: Optional[list] = None
    colliders: Optional[np.ndarray] = None
    fields: Optional[tuple] = None


def group_from_interleaved(name: str, strands: StrandSet, follow: int, params: SimParams) -> SimGroup:
    """A group from strands laid out guide-first (each guide then its ``follow`` follow hairs,
    as formats.tressfx.generate_follow_hairs makes them)."""
    counts = strands.points_per_strand
    if follow <= 0:
        return SimGroup(name, strands, params)
    if strands.strand_count % (follow + 1) or len(np.unique(counts)) != 1:
        raise SimError(f"{name}: follow hairs need one vertex count and {follow + 1} strands per guide")
    n = int(counts[0])
    blocks = strands.points.reshape(-1, follow + 1, n, 3)
    guides = StrandSet.from_counts(np.ascontiguousarray(blocks[:, 0]).reshape(-1, 3), n, name=strands.name)
    return SimGroup(name, guides, params, follow, np.ascontiguousarray(blocks[:, 1:]))


@dataclass
class FrameStats:
    frame: int
    max_length_error: float = 0.0
    mean_length_error: float = 0.0
    max_root_drift: float = 0.0
    shape_residual: float = 0.0
    # Energies of the guides' vertices, unit mass each, in scene units^2 / s^2; the potential gives the
    # scale a reader holds the kinetic against (how much of the groom's energy still moves):
    kinetic_energy: float = 0.0        # 1/2 sum |v|^2, v = (x_f - x_{f-1}) * fps: the frames' own motion (0 at start)
    solver_kinetic_energy: float = 0.0  # the same of the velocity the solver carries on (the last substep's move
    #                                    times fps * substeps, the DFTL correction in it: not 0 at rest)
    potential_energy: float = 0.0      # sum g * height along -gravity_direction relative to the start frame's pose
    nan_count: int = 0
    slowed_vertices: int = 0
    gpu_ms: float = 0.0
    wall_ms: float = 0.0

    def as_dict(self) -> dict:
        return {k: (round(v, 7) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


class _Group:
    """One group's solver state: SimHair, clamped parameters, follow map, backend."""

    def __init__(self, group: SimGroup, fps: float, gpu):
        self.group = group
        self.params, self.notes = group.params.clamped(1.0 / fps)
        self.hair = SimHair(group.guides)
        self.follow = None
        if group.follow_rest is not None:
            g = group.guides.strand_count
            n = group.follow_rest.shape[2]
            self.follow = FollowMap(self.hair.rest.reshape(g, n, 3), group.follow_rest.reshape(-1, n, 3),
                                    np.repeat(np.arange(g), group.follow))
        self.solver = None
        if gpu is not None:
            from .gpu import GpuSolver
            self.solver = GpuSolver(gpu, self.hair)

    def release(self):
        if self.solver is not None:
            self.solver.release()
            self.solver = None


class Simulation:
    """Steps ``groups`` at ``fps`` from ``start``; ``pose(frame)`` gives the head's pose.

    ``backend``: "gpu" (compute shaders; refused on a context without them), "numpy" (the
    reference), or "auto" (the GPU where it has compute shaders). ``measure``: each frame's
    residuals and energy in ``stats`` (numpy work on the state, ~60 ms a frame for the
    ponytail's guides); without it only the NaN count and the timings (playback)."""

    def __init__(self, groups: list, fps: float, pose: Callable[[int], HeadPose], colliders: tuple = (),
                 start: int = 0, backend: str = "auto", gpu=None, measure: bool = True, fields: tuple = ()):
        if not (np.isfinite(fps) and fps > 0):
            raise SimError(f"frames per second must be finite and > 0, got {fps}")
        if backend not in ("auto", "gpu", "numpy"):
            raise SimError(f"backend must be auto, gpu or numpy, not {backend!r}")
        self.fps, self.pose, self.start, self.measure = float(fps), pose, int(start), bool(measure)
        self.colliders = [c if isinstance(c, Collider) else Collider(*c) for c in colliders]
        self.fields = tuple(fields)          # SignedDistanceFields in head space: they move with it
        self.gpu, self.backend = self._backend(backend, gpu)
        self.groups = [_Group(g, self.fps, self.gpu) for g in groups]
        self.notes = sorted({n for g in self.groups for n in g.notes})
        self.frame = self.start
        self.stats: list = []
        self._cache: dict = {}
        self._cache_every = 1
        self.reset()

    def _backend(self, backend: str, gpu):
        if backend == "numpy":
            return None, "numpy"
        from ..gpu.gl_context import as_gpu_context
        try:
            context = as_gpu_context(gpu)
        except Exception as exc:  # noqa: BLE001 - no GL at all: the reference, said in the notes
            if backend == "gpu":
                raise SimError(f"no GPU context for the simulation ({exc})") from None
            return None, "numpy"
        if not context.tier.compute:
            if backend == "gpu":
                raise SimError("the GPU context has no compute shaders (OpenGL 4.3); use the numpy reference")
            return None, "numpy"
        return context, "gpu"

    # -- poses ------------------------------------------------------------------------------
    def targets(self, frame: int) -> list:
        pose = self.pose(frame)
        m = np.asarray(pose.matrix, np.float64)
        scale = float(np.cbrt(abs(np.linalg.det(m[:3, :3])))) or 1.0
        rotation = (m[:3, :3] / scale).astype(np.float32)
        if pose.colliders is not None:
            colliders = np.asarray(pose.colliders, np.float32).reshape(-1, 8)
        else:
            colliders = np.array([self._collider_row(c, m, scale) for c in self.colliders], np.float32).reshape(-1, 8)
        if pose.fields is not None:
            fields = tuple(pose.fields)
        else:
            head_from_world = np.linalg.inv(m) if self.fields else None
            fields = tuple(FieldPose(f, head_from_world) for f in self.fields)
        out = []
        for i, g in enumerate(self.groups):
            if pose.points is not None:
                points = np.asarray(pose.points[i], np.float32)
            else:
                rest = g.hair.rest.astype(np.float64)
                points = (rest @ m[:3, :3].T + m[:3, 3]).astype(np.float32)
            out.append(Targets(points, rotation, colliders, fields))
        return out

    @staticmethod
    def _collider_row(c: Collider, m: np.ndarray, scale: float) -> list:
        a = m[:3, :3] @ np.asarray(c.a, np.float64) + m[:3, 3]
        b = m[:3, :3] @ np.asarray(c.b if c.b is not None else c.a, np.float64) + m[:3, 3]
        r1 = c.radius if c.radius_b is None else c.radius_b
        return [*a, c.radius * scale, *b, r1 * scale]

    # -- stepping ---------------------------------------------------------------------------
    def reset(self) -> None:
        rest = self.targets(self.start)
        for g, t in zip(self.groups, rest):
            g.hair.reset(t)
            margin = g.params.collision_margin * g.params.units_per_metre
            g.hair.collision_slack = collision_slack(t.points, t.colliders, t.fields, margin) \
                if len(t.colliders) or t.fields else None
            if g.solver is not None:
                g.solver.upload()
        self._rest_points = [t.points.astype(np.float64) for t in rest]    # potential energy's zero
        self.frame = self.start
        self.stats = [self._measure(self.start, rest, {}, 0.0, 0.0, None)]
        self._stats_at = {self.start: self.stats[0]}    # every frame stepped since the reset, for _restore
        self._cache = {self.start: self._snapshot()}

    def _snapshot(self) -> list:
        return [g.hair.state() for g in self.groups]

    def _restore(self, frame: int) -> None:
        for g, state in zip(self.groups, self._cache[frame]):
            g.hair.restore(state)
            if g.solver is not None:
                g.solver.upload()
        self.frame = frame
        # the stats as they were when these frames were stepped (a cached frame past the last stats,
        # left by an earlier jump back, has its own there: every cached frame was stepped)
        self.stats = [self._stats_at[f] for f in range(self.start, frame + 1)]

    def goto(self, frame: int) -> None:
        """Bring the state to ``frame``: from the cache when it is there, else forward from the
        nearest cached frame before it (before the start: the rest pose)."""
        frame = max(int(frame), self.start)
        if frame < self.frame or frame in self._cache:
            self._restore(max(f for f in self._cache if f <= frame))
        while self.frame < frame:
            self.step()

    def step(self) -> FrameStats:
        before, after = self.targets(self.frame), self.targets(self.frame + 1)
        previous = [g.hair.positions.astype(np.float64) for g in self.groups] if self.measure else None
        dt = 1.0 / self.fps
        counters: dict = {}
        wall = time.perf_counter()
        gpu_ms = 0.0
        for g, t0, t1 in zip(self.groups, before, after):
            if g.solver is not None:
                g.solver.step(g.params, dt, t0, t1, self.frame - self.start, counters)
                g.solver.download()
                gpu_ms += g.solver.gpu_ms
            else:
                reference.step(g.hair, g.params, dt, t0, t1, self.frame - self.start, counters)
        wall_ms = (time.perf_counter() - wall) * 1e3
        self.frame += 1
        stats = self._measure(self.frame, after, counters, gpu_ms, wall_ms, previous)
        self.stats.append(stats)
        self._stats_at[self.frame] = stats
        if (self.frame - self.start) % self._cache_every == 0:
            self._cache[self.frame] = self._snapshot()
            self._thin_cache()
        return stats

    def _thin_cache(self) -> None:
        size = sum(a.nbytes for state in self._cache.values() for s in state for a in s.values())
        if size > CACHE_BYTES:
            self._cache_every *= 2
            self._cache = {f: s for f, s in self._cache.items()
                           if (f - self.start) % self._cache_every == 0 or f == self.frame}

    # -- output -----------------------------------------------------------------------------
    def group_points(self, targets: Optional[list] = None) -> list:
        """Each group's points now, guides with their follow hairs in the input's order."""
        targets = targets or self.targets(self.frame)
        out = []
        for g, t in zip(self.groups, targets):
            guides = g.hair.positions
            if g.follow is None:
                out.append(guides.copy())
                continue
            n = g.group.follow_rest.shape[2]
            if g.solver is not None:
                follow = g.solver.follow(g.follow, t)
            else:
                frames = reference.head_root_frames(g.hair, g.hair.buckets[0], 0, t)
                follow = g.follow.follow(guides.reshape(-1, n, 3), frames)
            blocks = np.concatenate([guides.reshape(-1, 1, n, 3), follow.reshape(-1, g.group.follow, n, 3)], axis=1)
            out.append(blocks.reshape(-1, 3))
        return out

    def _measure(self, frame: int, targets: list, counters: dict, gpu_ms: float, wall_ms: float,
                 previous: Optional[list]) -> FrameStats:
        """The state's residuals and energies; ``previous``: each group's guide points at the
        frame before (None at the start, whose kinetic energy is 0)."""
        stats = FrameStats(frame, gpu_ms=gpu_ms, wall_ms=wall_ms, slowed_vertices=int(counters.get("slowed_vertices", 0)))
        length_errors, residuals, energies, drifts, nans = [], [], np.zeros(3), [], 0
        for i, (g, t) in enumerate(zip(self.groups, targets)):
            p = g.hair.positions
            nans += int((~np.isfinite(p)).sum())
            if not self.measure:
                continue
            for b, idx in enumerate(g.hair.buckets):
                s = p[idx]
                rest = g.hair.rest_lengths[b]
                seg = np.linalg.norm(s[:, 1:] - s[:, :-1], axis=2)
                ok = rest > 1e-12
                length_errors.append((np.abs(seg - rest)[ok] / rest[ok]).astype(np.float64))
                residuals.append(shape_residual(s, reference.head_root_frames(g.hair, idx, b, t), g.hair.rest_local[b]))
                drifts.append(float(np.abs(s[:, 0] - t.points[idx[:, 0]]).max(initial=0.0)))
            energies += self._energies(g, None if previous is None else previous[i], self._rest_points[i])
        errors = np.concatenate(length_errors) if length_errors else np.zeros(0)
        finite = errors[np.isfinite(errors)]
        stats.max_length_error = float(finite.max(initial=0.0))
        stats.mean_length_error = float(finite.mean()) if len(finite) else 0.0
        stats.max_root_drift = max(drifts, default=0.0)
        res = np.concatenate(residuals) if residuals else np.zeros(0)
        res = res[np.isfinite(res)]
        stats.shape_residual = float(res.mean()) if len(res) else 0.0
        energies[~np.isfinite(energies)] = np.inf
        stats.kinetic_energy, stats.solver_kinetic_energy, stats.potential_energy = (float(e) for e in energies)
        stats.nan_count = nans
        return stats

    def _energies(self, g: _Group, previous: Optional[np.ndarray], rest: np.ndarray) -> np.ndarray:
        """(kinetic, solver's kinetic, potential) energy of one group's guides (FrameStats): the
        kinetic from the frame before's points, unit mass per vertex; the potential with the
        solver's own gravity (its direction normalised the same way)."""
        p = g.hair.positions.astype(np.float64)
        v = (p - previous) * self.fps if previous is not None else np.zeros_like(p)
        carried = (p - g.hair.previous) * (self.fps * g.params.substeps)
        down = safe_normalize(np.asarray(g.params.gravity_direction, np.float64), np.array([0.0, 0.0, -1.0]))
        height = -((p - rest) @ down.astype(np.float64))
        return np.array([0.5 * float(np.einsum("ij,ij->", v, v)),
                         0.5 * float(np.einsum("ij,ij->", carried, carried)),
                         g.params.gravity * g.params.units_per_metre * float(height.sum())])

    def release(self) -> None:
        for g in self.groups:
            g.release()


def shape_residual(strands: np.ndarray, root_frame: np.ndarray, rest_local: np.ndarray) -> np.ndarray:
    """Per segment: how far it is from its rest bend -- |segment - rest vector turned into
    its parent's current frame| / |rest vector| (0 in the rest pose; the local shape
    constraints' residual)."""
    frame = root_frame
    out = np.empty(rest_local.shape[:2], np.float64)
    for j in range(strands.shape[1] - 1):
        seg = strands[:, j + 1] - strands[:, j]
        goal = np.einsum("sij,sj->si", frame, rest_local[:, j])
        out[:, j] = np.linalg.norm(seg - goal, axis=1) / np.maximum(np.linalg.norm(rest_local[:, j], axis=1), 1e-12)
        frame = transported(frame, seg)
    return out.reshape(-1)
