"""The GPU strand solver: reference.step's stages as compute kernels (gpu_shaders/sim/) on a
state that stays on the GPU between steps; the follow hairs carried on the GPU too.

A substep is two dispatches: ``sim/head_motion.comp`` (one strand per thread: the roots'
targets, the head-carried root frames, the turn and share shock propagation gives each strand,
the root velocity) and ``sim/step_strands.comp`` once per padded size N (TressFX's layout: a
work group of STRAND_GROUP threads holds STRAND_GROUP / N strands whose vertex counts round up
to the power of two N, lane i on vertex i; the stages of reference.substep in order, the
strands in shared memory where a stage reads neighbours; one program per N and per set of the
stages the parameters turn off, those compiled out). Short strands so fill a group as one long
strand does: on llvmpipe a group costs the same however few of its lanes have a vertex. What
the kernels need of the poses goes up once a step: the start and end target points (the
substeps' poses are lerped on the GPU with Targets.lerp's rounding) and a small table per
substep (gpu_substeps.substep_table: the head's rotation before and after, from Targets.lerp on
the CPU, the capsules before and after, the collider meshes' fields after with their carries). The rest data goes up once, the strand list of each padded size with it.

Tier 3.3 has no compute shaders: GpuSolver raises SimError and the caller steps the numpy
reference. Every public call leaves the GL state as it found it (gl_state.preserved)."""
from __future__ import annotations

import numpy as np

from ..gpu import gl_state
from ..gpu.dispatch import dispatch_groups
from ..gpu.gl_context import GpuContext
from ..gpu.shader_interface import prefixed
from ..gpu.timers import TimerPool
from ..gpu.uniforms import set_uniforms
from .constraints import BACKTRACKS, scaled_compliance
from .frames import safe_normalize
from .hair import STATE, FollowMap, SimHair, Targets
from .params import MAX_VERTICES, SimError, SimParams, velocity_kept
from .gpu_substeps import MAX_FIELDS, SUBSTEP_VEC4S, columns, substep_table
from .sdf import gpu_record, sdf_defines

F32 = np.float32

# Shader storage bindings of the sim kernels (HP_SIM_SSBO_<NAME> in the shaders). Each call
# binds what it uses and gives the previous bindings back (gl_state.preserved keeps 0 .. 15);
# 14 is the mesh colliders' (sdf.glsl's HP_SIM_SSBO_SDF).
SIM_SSBO = {"OFFSETS": 0, "REST_FRAMES": 1, "REST_SEGMENTS": 2, "STATE": 3, "TARGETS": 4, "SUBSTEPS": 5,
            "COUNTER": 6, "FOLLOW_ROOTS": 7, "FOLLOW_FRAMES": 8, "FOLLOW_GUIDES": 9, "FOLLOW_OFFSETS": 10,
            "FOLLOW_POINTS": 11, "SLACK": 12, "MOTION": 13, "SDF": 14, "STRAND_LIST": 15}
MOTION_VEC4S = 8        # per strand: turn (3 columns), root before + share, root after, root frame (3)
ITEM_GROUP = 64         # the work group of the one-item-per-thread kernels (all but step_strands)
STRAND_GROUP = MAX_VERTICES   # step_strands' work group: one strand of the most vertices fills it


def sim_defines() -> dict:
    """The defines every sim kernel is built with (the solver's shader interface: the kernels use
    these names, never the numbers)."""
    out = {"HP_SIM_GROUP_SIZE": STRAND_GROUP, "HP_SIM_ITEM_GROUP": ITEM_GROUP,
           "HP_SIM_SUBSTEP_VEC4S": SUBSTEP_VEC4S, "HP_SIM_MOTION_VEC4S": MOTION_VEC4S,
           "HP_SIM_BACKTRACKS": BACKTRACKS, "HP_SIM_MAX_FIELDS": MAX_FIELDS}
    out.update(prefixed("HP_SIM_SSBO_", SIM_SSBO))
    out.update(sdf_defines())
    return out


def global_reach(global_range: float) -> np.ndarray:
    """Per vertex count n (0..MAX_VERTICES): how many vertices from the root global shape
    reaches (constraints.global_reach: i < n * range; the root itself is never pulled)."""
    return np.array([sum(1 for i in range(n) if i < n * global_range) for n in range(MAX_VERTICES + 1)], np.int32)


def strand_lanes(n: int) -> int:
    """The padded size of a strand of ``n`` (2 .. MAX_VERTICES) vertices: the threads it takes
    in step_strands.comp's group, the power of two at or above n."""
    return 1 << max(int(n) - 1, 1).bit_length()


def lane_lists(offsets: np.ndarray) -> list:
    """(lanes N, the strands padded to N in strand order) per padded size, N ascending: the
    strand list step_strands.comp's dispatch of each N reads."""
    counts = np.diff(np.asarray(offsets))
    sizes = np.unique(counts)
    lanes = np.array([strand_lanes(n) for n in sizes], np.int64)[np.searchsorted(sizes, counts)]
    return [(int(n), np.flatnonzero(lanes == n).astype(np.uint32)) for n in np.unique(lanes)]


def _set_uniforms(program, values: dict) -> None:
    """uniforms.set_uniforms, but an int array is cut to the length the compiler kept (it
    drops the elements a specialized program can never index)."""
    for name, value in values.items():
        if name in program and isinstance(value, bytes):
            values = {**values, name: value[:4 * max(program[name].array_length, 1)]}
    set_uniforms(program, values)


def _alpha(stiffness: float, h) -> float:
    """constraints.scaled_compliance of a stiffness the step uses (a stage with stiffness <= 0 is
    compiled out: 0 for its uniform, not the infinite compliance)."""
    return float(scaled_compliance(stiffness, h)) if stiffness > 0.0 else 0.0


class GpuSolver:
    """One SimHair's simulation on the GPU: ``upload`` the CPU state, ``step`` as often as
    wanted (the state stays on the GPU), ``download`` it back, ``follow`` for the follow hairs;
    ``release`` frees the buffers (the programs belong to the context's ProgramCache)."""

    def __init__(self, gpu: GpuContext, hair: SimHair, timed: bool = True):
        if not gpu.tier.compute:
            raise SimError(f"the GPU solver needs compute shaders (GL 4.3); this context is tier {gpu.tier.name}: "
                           f"step with the numpy reference (addon.sim.reference.step)")
        points = len(hair.positions)
        state_bytes = len(STATE) * 12 * points
        if gpu.max_storage_block_bytes and state_bytes > gpu.max_storage_block_bytes:
            raise SimError(f"{points} simulated points need a {state_bytes} byte state buffer; this GPU binds at "
                           f"most {gpu.max_storage_block_bytes} bytes to one shader storage block")
        self.gpu = gpu
        self.hair = hair
        self.point_count = points
        self.strand_count = hair.strand_count
        self.gpu_ms = 0.0
        self.released = False
        self.buffers: dict = {}
        self._follow_map = None
        self._defines = sim_defines()
        self._reach_cache: dict = {}
        self._slack_count = 0
        self._field_key, self._field_firsts, self._field_refs = None, np.zeros(MAX_FIELDS, np.uint32), ()
        self._step_programs: dict = {}      # by the lanes and the step's flags (the ProgramCache owns them)
        self._lists: list = []              # (lanes, first entry, strands) per padded size
        ctx = gpu.ctx
        gpu.make_current()
        try:
            with gl_state.preserved():
                self._create(ctx, timed)
        except BaseException:
            self.release()
            raise

    def _create(self, ctx, timed: bool) -> None:
        """The programs and buffers; the rest data uploaded once, then the state."""
        gpu, hair, points = self.gpu, self.hair, self.point_count
        self.timers = TimerPool(ctx, enabled=timed, wall=gpu.software)
        self._motion_program = gpu.programs.compute("sim/head_motion.comp", gpu.tier, self._defines)
        self._frames_program = gpu.programs.compute("sim/guide_frames.comp", gpu.tier, self._defines)
        self._follow_program = gpu.programs.compute("sim/follow_hairs.comp", gpu.tier, self._defines)
        offsets = np.asarray(hair.offsets)
        rest_frames = np.zeros((self.strand_count, 3, 3), np.float32)
        rest_segments = np.zeros((points, 4), np.float32)
        for b, idx in enumerate(hair.buckets):
            strands = np.searchsorted(offsets[:-1], idx[:, 0])
            rest_frames[strands] = np.swapaxes(hair.rest_root_frames[b], 1, 2)   # column-major
            rest_segments[idx[:, :-1], :3] = hair.rest_local[b]
            rest_segments[idx[:, :-1], 3] = hair.rest_lengths[b]
        self.buffers["offsets"] = ctx.buffer(offsets.astype(np.uint32).tobytes())
        lists = lane_lists(offsets)
        firsts = np.cumsum([0] + [len(strands) for _, strands in lists])
        self._lists = [(lanes, int(first), len(strands)) for (lanes, strands), first in zip(lists, firsts)]
        self.buffers["strand_list"] = ctx.buffer(np.concatenate([strands for _, strands in lists]).tobytes())
        self.buffers["rest_frames"] = ctx.buffer(rest_frames.tobytes())
        self.buffers["rest_segments"] = ctx.buffer(rest_segments.tobytes())
        self.buffers["state"] = ctx.buffer(reserve=len(STATE) * 12 * points)
        self.buffers["targets"] = ctx.buffer(reserve=2 * 12 * points)
        self.buffers["substeps"] = ctx.buffer(reserve=16 * SUBSTEP_VEC4S)
        self.buffers["counter"] = ctx.buffer(reserve=4)
        self.buffers["motion"] = ctx.buffer(reserve=16 * MOTION_VEC4S * self.strand_count)
        self._upload()

    # -- state ----------------------------------------------------------------------------
    def _check(self) -> None:
        if self.released:
            raise SimError("this GpuSolver was released")
        self.gpu.make_current()

    def _upload(self) -> None:
        state, size = self.buffers["state"], 12 * self.point_count
        for region, name in enumerate(STATE):
            state.write(np.ascontiguousarray(getattr(self.hair, name), np.float32), offset=region * size)
        slack = getattr(self.hair, "collision_slack", None)
        if slack is None:
            slack = np.zeros((self.point_count, 0), np.float32)
        slack = np.ascontiguousarray(slack, np.float32)
        if slack.ndim != 2 or len(slack) != self.point_count:
            raise SimError(f"SimHair.collision_slack has shape {slack.shape}; expected ({self.point_count}, colliders)")
        old = self.buffers.get("slack")
        if old is None or old.size < max(slack.nbytes, 16):
            if old is not None:
                old.release()
            self.buffers["slack"] = self.gpu.ctx.buffer(reserve=max(slack.nbytes, 16))
        if slack.size:
            self.buffers["slack"].write(slack.tobytes())
        self._slack_count = slack.shape[1] if slack.size else 0

    def upload(self) -> None:
        """The SimHair's state (hair.STATE: positions, previous positions, root velocities) and
        collision slack to the GPU (after a reset or restore on the CPU side)."""
        self._check()
        with gl_state.preserved():
            self._upload()

    def download(self) -> None:
        """The GPU state into the SimHair's arrays (in place)."""
        self._check()
        size = 12 * self.point_count
        names = STATE
        for name in names:
            array = getattr(self.hair, name)
            if array.dtype != np.float32 or not array.flags.c_contiguous or array.shape != (self.point_count, 3):
                raise SimError(f"SimHair.{name} must stay a C-contiguous ({self.point_count}, 3) float32 array")
        with gl_state.preserved():
            self.gpu.ctx.memory_barrier()
            for region, name in enumerate(names):
                self.buffers["state"].read_into(getattr(self.hair, name), size=size, offset=region * size)

    # -- one step -------------------------------------------------------------------------
    def _targets_points(self, targets: Targets, which: str) -> np.ndarray:
        points = np.asarray(targets.points)
        if points.shape != (self.point_count, 3):
            raise SimError(f"the {which} targets have points of shape {points.shape}; the hair has "
                           f"({self.point_count}, 3)")
        return np.ascontiguousarray(points, np.float32)

    def _upload_fields(self, fields: tuple) -> np.ndarray:
        """The fields' records (sdf.gpu_record) to the sdf buffer, uploaded again only when
        the fields themselves change; each record's first float."""
        key = tuple(id(pose.field) for pose in fields)
        if key != self._field_key:
            records = [gpu_record(pose.field, pose.world_to_local) for pose in fields]
            data = np.concatenate(records) if records else np.zeros(4, np.float32)
            old = self.buffers.get("sdf")
            if old is None or old.size < data.nbytes:
                if old is not None:
                    old.release()
                self.buffers["sdf"] = self.gpu.ctx.buffer(reserve=data.nbytes)
            self.buffers["sdf"].write(data.tobytes())
            firsts = np.zeros(MAX_FIELDS, np.uint32)
            firsts[:len(records)] = np.cumsum([0] + [len(r) for r in records])[:-1]
            self._field_key, self._field_firsts = key, firsts
            self._field_refs = tuple(pose.field for pose in fields)     # the ids stay theirs
        return self._field_firsts

    def _reach(self, global_range: float) -> bytes:
        key = float(global_range)
        if key not in self._reach_cache:
            self._reach_cache[key] = global_reach(key).tobytes()
        return self._reach_cache[key]

    def _uniforms(self, params: SimParams, dt: float, n_sub: int, step_index: int, colliders: int,
                  firsts: np.ndarray, fields: int) -> tuple:
        """The kernels' uniforms, each computed as reference.substep computes it (float32):
        (head_motion.comp's, which sim_common.glsl and sim_step.glsl declare; step_strands.comp's,
        those and its own)."""
        h = F32(dt / n_sub)
        upm = F32(params.units_per_metre)
        gravity = safe_normalize(np.asarray(params.gravity_direction, np.float32), F32([0, 0, -1])) \
            * F32(params.gravity) * upm
        wind_dir = safe_normalize(np.asarray(params.wind_direction, np.float32), F32([1, 0, 0]))
        max_move = F32(params.max_speed) * upm * h      # float64 in numpy 1.x; compared as float32
        seed = int(params.wind_seed)
        motion = {
            "sim_point_count": self.point_count, "sim_strand_count": self.strand_count,
            "sim_collider_count": colliders, "sim_field_count": fields, "sim_h": float(h),
            "sim_vsp_threshold": float(F32(params.vsp_threshold * params.units_per_metre)),
            "sim_vsp_speed": float(F32(params.vsp_speed * params.units_per_metre)),
            "sim_vsp_share": float(F32(params.vsp_coefficient)),
        }
        return motion, {
            **motion,
            "sim_h2": float(h * h), "sim_keep": float(F32(velocity_kept(params.damping, float(h)))),
            "sim_gravity": tuple(float(x) for x in gravity),
            "sim_global_alpha": _alpha(params.global_stiffness, h),
            "sim_global_reach": self._reach(params.global_range),
            "sim_local_alpha": _alpha(params.local_stiffness, h),
            "sim_local_damping": float(F32(params.local_damping)),
            "sim_length_alpha": _alpha(params.length_stiffness, h),
            "sim_wind_direction": tuple(float(x) for x in wind_dir),
            "sim_wind_turbulence": float(F32(params.wind_turbulence)),
            "sim_wind_scale": float(F32(params.wind_strength * params.units_per_metre)),
            "sim_wind_seed": tuple((seed * 3 + axis) % (1 << 32) for axis in range(3)),
            "sim_noise_step": (int(step_index) * n_sub) % (1 << 32),
            "sim_ftl_damping": float(F32(params.ftl_damping)),
            "sim_slack_count": self._slack_count,
            "sim_max_move": float(F32(max_move)),
            "sim_field_first": firsts.astype(np.uint32).tobytes(),
            "sim_margin": float(F32(params.collision_margin * params.units_per_metre)),
            "sim_friction": float(F32(params.friction)),
        }

    def _step_program(self, params: SimParams, colliders: int, lanes: int, h):
        """step_strands.comp for strands padded to ``lanes`` vertices with the stages ``params``
        turns off compiled out (the reference's own tests: a stage with stiffness <= 0, no
        iterations or no colliders -- ``colliders`` counts the capsules and fields -- returns early), its iteration counts as constants, and SHAKE
        for rigid lengths or the XPBD passes for compliant ones (constraints.shape_and_lengths:
        alpha / h^2 > 0 at the substep ``h``): one program per combination used (each ~25 ms to
        build on llvmpipe, kept in the context's ProgramCache)."""
        local = max(int(params.local_iterations), 0) if params.local_stiffness > 0.0 else 0
        lengths = max(int(params.length_iterations), 0) if params.length_stiffness > 0.0 else 0
        flags = {"HP_SIM_STRAND_LANES": int(lanes), "HP_SIM_WIND": int(params.wind_strength > 0.0),
                 "HP_SIM_GLOBAL": int(params.global_stiffness > 0.0),
                 "HP_SIM_LOCAL": int(local > 0), "HP_SIM_LOCAL_ITERATIONS": local,
                 "HP_SIM_LENGTH_ITERATIONS": lengths,
                 "HP_SIM_INEXTENSIBLE": int(bool(params.inextensible)),
                 "HP_SIM_COLLIDE": int(bool(params.collisions) and colliders > 0)}
        if lengths and _alpha(params.length_stiffness, h) > 0.0:
            flags["HP_SIM_COMPLIANT_LENGTHS"] = 1       # a switch: SHAKE where it is not defined
        key = tuple(flags.items())
        program = self._step_programs.get(key)
        if program is None:
            program = self._step_programs[key] = self.gpu.programs.compute(
                "sim/step_strands.comp", self.gpu.tier, {**self._defines, **flags})
        return program

    def _bind(self, *names: str) -> None:
        for name in names:
            self.buffers[name].bind_to_storage_buffer(SIM_SSBO[name.upper()])

    def step(self, params: SimParams, dt: float, start: Targets, end: Targets, step_index: int = 0,
             stats: dict | None = None) -> None:
        """reference.step on the GPU state: ``dt`` seconds from the pose ``start`` to ``end`` in
        ``params.substeps`` substeps (``params`` already clamped). ``stats["slowed_vertices"]``
        grows by the vertices the speed limit slowed; ``gpu_ms`` is the step's GPU time (the
        wall clock around a finished dispatch on a software GL, whose timer reads ~0 for
        compute work)."""
        self._check()
        n_sub = max(int(params.substeps), 1)
        if not (np.isfinite(dt) and F32(dt / n_sub) > 0):
            raise SimError(f"the time step must be finite and > 0 seconds (in float32, per substep), got {dt}")
        start_points = self._targets_points(start, "start")
        end_points = self._targets_points(end, "end")
        table, colliders, fields = substep_table(params, start, end, n_sub)
        ctx, buffers = self.gpu.ctx, self.buffers
        with gl_state.preserved():
            firsts = self._upload_fields(fields)
            motion_uniforms, step_uniforms = self._uniforms(params, dt, n_sub, step_index, colliders, firsts,
                                                            len(fields))
            h = F32(dt / n_sub)
            programs = [(self._step_program(params, colliders + len(fields), lanes, h),
                         dispatch_groups(count, STRAND_GROUP // lanes)) for lanes, _, count in self._lists]
            buffers["targets"].write(start_points)
            buffers["targets"].write(end_points, offset=12 * self.point_count)
            if table.nbytes > buffers["substeps"].size:
                buffers["substeps"].release()
                buffers["substeps"] = ctx.buffer(reserve=table.nbytes)
            buffers["substeps"].write(table.tobytes())
            buffers["counter"].write(b"\0\0\0\0")
            _set_uniforms(self._motion_program, motion_uniforms)
            for (program, _), (_, first, count) in zip(programs, self._lists):
                _set_uniforms(program, {**step_uniforms, "sim_list_first": first, "sim_list_count": count})
            self._bind("offsets", "rest_frames", "rest_segments", "state", "targets", "substeps", "counter", "slack",
                       "motion", "sdf", "strand_list")
            motion_groups = dispatch_groups(self.strand_count, ITEM_GROUP)

            def substeps():
                for k in range(n_sub):
                    self._motion_program["sim_substep"].value = k
                    ctx.memory_barrier()
                    self._motion_program.run(*motion_groups)
                    ctx.memory_barrier()
                    for program, groups in programs:     # the padded sizes touch disjoint strands
                        if "sim_substep" in program:
                            program["sim_substep"].value = k
                        program.run(*groups)
            self.gpu_ms = self.timers.measure("sim_step", substeps)
            ctx.memory_barrier()
            if isinstance(stats, dict):
                slowed = int(np.frombuffer(buffers["counter"].read(size=4), np.uint32)[0])
                stats["slowed_vertices"] = stats.get("slowed_vertices", 0) + slowed

    # -- follow hairs ---------------------------------------------------------------------
    def _follow_buffers(self, follow_map: FollowMap, guides: int, n: int) -> int:
        """Upload ``follow_map``'s rest data (once per map); returns its follow hair count."""
        offsets = np.asarray(follow_map.offsets, np.float32)
        guide_of = np.asarray(follow_map.guide_of)
        if offsets.ndim != 3 or offsets.shape[1:] != (n, 3) or guide_of.shape != offsets.shape[:1]:
            raise SimError(f"the follow map has offsets of shape {offsets.shape} and {guide_of.shape} guide "
                           f"indices; its guides have {n} points")
        if len(guide_of) and (guide_of.min() < 0 or guide_of.max() >= guides):
            raise SimError(f"the follow map names guides {int(guide_of.min())}..{int(guide_of.max())}; "
                           f"there are {guides}")
        if self._follow_map is follow_map:
            return len(guide_of)
        ctx, count = self.gpu.ctx, len(guide_of)
        limit = self.gpu.max_storage_block_bytes
        if limit and max(16 * count * n, 48 * guides * n) > limit:
            raise SimError(f"{count} follow hairs of {n} points need {16 * count * n} byte buffers; this GPU binds "
                           f"at most {limit} bytes to one shader storage block")
        self._release_follow()
        self.buffers["follow_roots"] = ctx.buffer(reserve=max(24 * guides, 16))
        self.buffers["follow_frames"] = ctx.buffer(reserve=max(48 * guides * n, 16))
        self.buffers["follow_guides"] = ctx.buffer(guide_of.astype(np.uint32).tobytes() or b"\0" * 16)
        padded = np.zeros((count, n, 4), np.float32)     # vec4 reads are ~30% faster on llvmpipe
        padded[..., :3] = offsets
        self.buffers["follow_offsets"] = ctx.buffer(padded.tobytes() or b"\0" * 16)
        self.buffers["follow_points"] = ctx.buffer(reserve=max(12 * count * n, 16))
        self._follow_map = follow_map
        return count

    def follow(self, follow_map: FollowMap, guide_rotation_targets: Targets) -> np.ndarray:
        """The follow hairs' points (F, n, 3) float32 for the guides where the GPU has them
        now: FollowMap.follow with the guides' head-carried root frames from
        ``guide_rotation_targets`` (reference.head_root_frames). The guides are this hair's
        strands, all of one vertex count."""
        self._check()
        hair = self.hair
        if len(hair.buckets) != 1:
            raise SimError(f"follow hairs need guides of one vertex count; these have "
                           f"{len(hair.buckets)} different counts")
        idx = hair.buckets[0]
        guides, n = idx.shape
        points = self._targets_points(guide_rotation_targets, "guide rotation")
        roots = np.ascontiguousarray(points[idx[:, :2]])                        # (G, 2, 3)
        ctx = self.gpu.ctx
        with gl_state.preserved():
            count = self._follow_buffers(follow_map, guides, n)
            out = np.empty((count, n, 3), np.float32)
            if count == 0:
                return out
            self.buffers["follow_roots"].write(roots.tobytes())
            set_uniforms(self._frames_program, {
                "sim_point_count": self.point_count, "sim_guide_count": guides, "sim_guide_points": n,
                "sim_rotation": columns(guide_rotation_targets.rotation).tobytes()})
            set_uniforms(self._follow_program, {
                "sim_point_count": self.point_count, "sim_follow_vertex_count": count * n, "sim_guide_points": n})
            self._bind("offsets", "rest_frames", "state", "follow_roots", "follow_frames", "follow_guides",
                       "follow_offsets", "follow_points")
            ctx.memory_barrier()
            self._frames_program.run(*dispatch_groups(guides, ITEM_GROUP))
            ctx.memory_barrier()
            self._follow_program.run(*dispatch_groups(count * n, ITEM_GROUP))
            ctx.memory_barrier()
            self.buffers["follow_points"].read_into(out, size=out.nbytes)
        return out

    # -- release --------------------------------------------------------------------------
    def _release_follow(self) -> None:
        for name in ("follow_roots", "follow_frames", "follow_guides", "follow_offsets", "follow_points"):
            buf = self.buffers.pop(name, None)
            if buf is not None:
                buf.release()
        self._follow_map = None

    def release(self) -> None:
        """Free the solver's buffers (its programs stay in the context's ProgramCache, which
        made them). Idempotent."""
        if self.released:
            return
        self.gpu.make_current()
        for buf in self.buffers.values():
            buf.release()
        self.buffers.clear()
        self._follow_map = None
        self.released = True
