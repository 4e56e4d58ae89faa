"""The overlay's pacing (no bpy): when a frame is a navigation frame, a refined one or a
full-quality one (``Pacer``), and how many strands a navigation frame draws (``NavigationBudget``).

The navigation budget: while the view moves, a share of the strands sized so a
redraw costs about ``budget_ms``, from the measured cost per drawn segment (no bpy; the
session feeds it each navigation frame's draw time and the segments it drew).

A frame's cost is close to proportional to the segments it draws (each is a quad of vertex
work and its fragments; bench_scaling.py; the budget's share is not widened for, so its
fragments drop with it), so the scale that meets the budget is the budget
over the measured milliseconds per segment, over the segments the frame would draw at scale 1.
The cost is smoothed over frames (one slow redraw, a shader compile say, does not halve the
next frame), and the scale never drops below ``MIN_SCALE`` (the thinned tier's own minimum
share still holds below that)."""
from __future__ import annotations

from typing import Optional

REST_SECONDS = 0.3       # rest before the refined frame
MIN_SCALE = 0.02
SMOOTHING = 0.5          # weight of the newest frame in the cost per segment


class NavigationBudget:
    def __init__(self, budget_ms: float):
        self.budget_ms = max(float(budget_ms), 1e-3)
        self.ms_per_segment: Optional[float] = None
        self.segments_at_scale_1: Optional[float] = None

    def note(self, draw_ms: float, drawn_segments: int, scale_used: float) -> None:
        """One navigation frame drawn at ``scale_used``: its wall time and segments drawn."""
        if drawn_segments <= 0 or not draw_ms > 0.0:
            return
        cost = draw_ms / drawn_segments
        self.ms_per_segment = cost if self.ms_per_segment is None else (
            SMOOTHING * cost + (1.0 - SMOOTHING) * self.ms_per_segment)
        self.segments_at_scale_1 = drawn_segments / max(scale_used, MIN_SCALE)

    def scale(self) -> float:
        """The share scale the next navigation frame draws at (1 until a frame was measured)."""
        if self.ms_per_segment is None or not self.segments_at_scale_1:
            return 1.0
        affordable = self.budget_ms / max(self.ms_per_segment, 1e-12)
        return min(max(affordable / self.segments_at_scale_1, MIN_SCALE), 1.0)


class Pacer:
    """Navigation mode while the view, the hair or the lights move (or playback runs); once
    everything rested ``rest`` seconds the calibrated share (a refined frame), then, where
    that frame thinned any object, every strand (full quality). The first frame is refined."""

    def __init__(self, rest: float = REST_SECONDS):
        self.rest = rest
        self.view = self.tokens = None
        self.moved_at = float("-inf")
        self.owes_full = False
        self.refined_for: Optional[float] = None    # the change the refined frame was drawn after
        self.owes_final = False

    def settled_stage(self, changed_at: float) -> str:
        """'refine' for the first rested frame after a change, 'full' after it."""
        since = max(self.moved_at, changed_at)
        if self.refined_for != since:
            self.refined_for = since
            return "refine"
        return "full"

    def navigating(self, view_key, tokens, busy: bool, changed_at: float, now: float) -> bool:
        first = self.view is None
        if not first and (view_key != self.view or tokens != self.tokens or busy):
            self.moved_at = now
        self.view, self.tokens = view_key, tokens
        self.owes_full = not first and self.remaining(now, changed_at) > 0.0
        return self.owes_full

    def remaining(self, now: float, changed_at: float) -> float:
        return self.rest - (now - max(self.moved_at, changed_at))
