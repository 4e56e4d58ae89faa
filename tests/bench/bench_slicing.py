"""The refined frame built in slices, headless: the demo groom (20k strands × 16) filling a
1311×786 view at full quality, drawn whole and sliced (render/slicing.py, 40 ms per call, waits
with the GIL released) on a render thread while a 10 ms ticker runs on this one -- the longest
gap between its ticks is what Blender's UI thread would wait on the offscreen path.

    PYTHONPATH=... python tests/bench/bench_slicing.py
"""
import os
import sys
import threading
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_renderer import EYE, SUN_DIRECTION, SUN_RADIANCE, demo_groom, demo_projection, look_at  # noqa: E402
from hair_preview.addon.gpu import gl_context  # noqa: E402
from hair_preview.addon.gpu.gpu_wait import finish_released  # noqa: E402
from hair_preview.addon.render import HairObject, Light, Renderer, Settings, View  # noqa: E402
from hair_preview.addon.render.slicing import Slices  # noqa: E402

WIDTH, HEIGHT = 1311, 786


def on_a_thread(work):
    """``work()``'s result, run on a thread of its own while this one ticks every 10 ms; and
    the moments of the ticks (perf_counter seconds)."""
    ticks, out, done = [time.perf_counter()], {}, threading.Event()

    def run():
        try:
            out["result"] = work()
        finally:
            done.set()
    thread = threading.Thread(target=run)
    thread.start()
    while not done.is_set():
        time.sleep(0.01)
        ticks.append(time.perf_counter())
    thread.join()
    return out["result"], np.array(ticks)


def longest_gap(ticks, start: float, end: float) -> float:
    """The longest gap between ticks that overlaps [start, end] (seconds)."""
    gaps = np.diff(ticks)
    overlap = (ticks[1:] > start) & (ticks[:-1] < end)
    return float(gaps[overlap].max(initial=0.0))


def frames():
    """On the render thread (its EGL context is its own): the frame whole, then sliced, each
    with its time and the moment it started and ended."""
    strands = demo_groom()
    lo, hi = strands.bbox()
    centre = (lo + hi) / 2
    view = View(look_at(EYE * 0.6 + centre * 0.4, centre), demo_projection(), WIDTH, HEIGHT)
    lights = [Light.sun(SUN_DIRECTION, (1.0, 1.0, 1.0), SUN_RADIANCE)]
    hair = HairObject("demo", strands, 1)
    context = gl_context.create_headless_context()
    renderer = Renderer(context)
    renderer.render(hair, view, lights, Settings(timing=False))       # buffers and programs
    out = []
    for slices in (None, Slices(0.04)):
        renderer.slices = slices
        if slices is not None:
            slices.wait = lambda: finish_released(context.ctx)
        start = time.perf_counter()
        frame = renderer.render(hair, view, lights, Settings(timing=False), read=("color", "depth"))
        out.append((start, time.perf_counter(), frame, slices))
    renderer.slices = None
    renderer.release()
    context.release()
    return out


def main():
    (whole, sliced), ticks = on_a_thread(frames)
    for name, (start, end, _, slices) in (("whole", whole), ("sliced", sliced)):
        print(f"{name:>6}: {(end - start) * 1e3:8.0f} ms, longest tick gap {longest_gap(ticks, start, end) * 1e3:6.0f} ms"
              + (f", {slices.report()}" if slices else ""))
    same = np.array_equal(whole[2].color, sliced[2].color) and np.array_equal(whole[2].depth, sliced[2].depth)
    print(f"sliced / whole time {(sliced[1] - sliced[0]) / (whole[1] - whole[0]):.2f}; images identical: {same}")


if __name__ == "__main__":
    main()
