"""GPU timers: the milliseconds of named pieces of GPU work (passes, compute steps).

Timer queries cannot be released in moderngl 5.13, so a pool keeps one per name for its
owner's life instead of one per pass and frame."""
from __future__ import annotations

import time
from typing import Callable

import moderngl

TIMER_SATURATED = 0xFFFFFFFF  # moderngl reads GL_TIME_ELAPSED as 32 bits: > 4.29 s saturates


class TimerPool:
    """Milliseconds per named piece of GPU work, from one reused timer query per name.

    Reading a query's result waits for the work, so a timed frame syncs once per pass: the
    viewport turns timing off. ``wall=True`` (software GL: llvmpipe reads ~0 for compute
    work) brackets the work with ``finish`` and takes the wall clock instead. Disabled,
    ``measure`` runs the work and returns 0."""

    def __init__(self, ctx: moderngl.Context, enabled: bool = True, wall: bool = False):
        self.ctx = ctx
        self.enabled = enabled
        self.wall = wall
        self._queries: dict = {}

    def measure(self, name: str, work: Callable[[], object]) -> float:
        if not self.enabled:
            work()
            return 0.0
        query = self._queries.get(name)
        if query is None:
            query = self._queries[name] = self.ctx.query(time=True)
        if self.wall:
            self.ctx.finish()
        start = time.perf_counter()
        with query:
            work()
        if self.wall:
            self.ctx.finish()
        elapsed = query.elapsed                    # waits for the GPU to finish the work
        wall_ms = (time.perf_counter() - start) * 1e3
        if self.wall or elapsed is None or elapsed < 0 or elapsed >= TIMER_SATURATED:
            return wall_ms
        return elapsed / 1e6

    @property
    def query_count(self) -> int:
        return len(self._queries)
