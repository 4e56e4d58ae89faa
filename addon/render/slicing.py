"""Strand draws in slices, for a frame built on a worker thread while Blender's UI thread
waits for nothing: Python's GIL passes between calls, never inside one, and software GL
(llvmpipe) shades a draw's vertices inside the call -- one draw of 20k strands × 16 held it
for 2-3 s. So a long draw is cut into calls that each last about ``budget_s`` (the size learnt
from the calls before: a GPU that queues its work returns at once and keeps one call), and the
caller may abandon the frame between two calls (the view moved) by ``abandoned()``. After a
draw the queued work is waited for with the GIL released (gpu_wait.finish_released).

Slices of one draw keep its primitive order (``first`` offsets gl_VertexID exactly as the whole
draw numbers it), so the image is the one draw's."""
from __future__ import annotations

import time
from typing import Callable, Optional

FIRST_SEGMENTS = 4096
MIN_SEGMENTS = 256


class FrameAbandoned(RuntimeError):
    """The caller no longer wants the frame being drawn (the view moved on)."""


class Slices:
    """How a frame's strand draws are cut: ``budget_s`` per call, ``abandoned()`` asked before
    each stoppable one. ``calls`` and ``longest_s`` say what it did (the frame report's)."""

    def __init__(self, budget_s: float = 0.04, abandoned: Callable[[], bool] = lambda: False,
                 wait: Optional[Callable[[], None]] = None):
        self.budget_s = float(budget_s)
        self.abandoned = abandoned
        self.wait = wait
        self.segments = FIRST_SEGMENTS
        self.calls = 0
        self.longest_s = 0.0

    def check(self) -> None:
        if self.abandoned():
            raise FrameAbandoned("the frame was abandoned: its view or hair changed")

    def draw(self, vao, mode: int, per_segment: int, segments: int, stoppable: bool = True) -> None:
        done = 0
        while done < segments:
            if stoppable:
                self.check()
            count = min(self.segments, segments - done)
            start = time.perf_counter()
            vao.render(mode, vertices=per_segment * count, first=per_segment * done)
            elapsed = time.perf_counter() - start
            done += count
            self.calls += 1
            self.longest_s = max(self.longest_s, elapsed)
            if count == self.segments:
                scale = min(max(self.budget_s / max(elapsed, 1e-6), 0.25), 4.0)
                self.segments = max(int(self.segments * scale), MIN_SEGMENTS)

    def settle(self) -> None:
        """Wait for the work queued so far with the GIL released (``wait``: gpu_wait's), so the
        next call that needs it done does not wait holding the GIL."""
        if self.wait is not None:
            self.wait()

    def report(self) -> dict:
        return {"calls": self.calls, "longest_call_ms": round(self.longest_s * 1e3, 1),
                "budget_ms": round(self.budget_s * 1e3, 1)}


def draw_segments(frame, vao, mode: int, per_segment: int, segments: int, stoppable: bool = True) -> None:
    """``segments`` strand segments of ``per_segment`` vertices each: one call, or in the
    frame's slices when it has them (``stoppable``: the frame may be abandoned before a slice;
    a pass that keeps its output between frames draws to the end)."""
    slices: Optional[Slices] = getattr(frame, "slices", None)
    if slices is None:
        vao.render(mode, vertices=per_segment * segments)
        return
    slices.draw(vao, mode, per_segment, segments, stoppable)
    slices.settle()


def settle(frame) -> None:
    """After a draw whose work the next call waits for (a full-screen resolve): that wait with
    the GIL released, when the frame is sliced."""
    slices: Optional[Slices] = getattr(frame, "slices", None)
    if slices is not None:
        slices.settle()
