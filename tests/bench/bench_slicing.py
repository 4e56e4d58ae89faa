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


def timed(renderer, hair, view, lights, slices):
    """(ms, longest tick gap ms, frame) of one frame rendered on a thread of its own."""
    gaps, out, stop = [], {}, threading.Event()

    def work():
        renderer.gpu.make_current()
        renderer.slices = slices
        if slices is not None:
            slices.wait = lambda: finish_released(renderer.gpu.ctx)
        start = time.perf_counter()
        out["frame"] = renderer.render(hair, view, lights, Settings(timing=False), read=("color", "depth"))
        out["ms"] = (time.perf_counter() - start) * 1e3
        renderer.slices = None
        stop.set()
    thread = threading.Thread(target=work)
    last = time.perf_counter()
    thread.start()
    while not stop.is_set():
        time.sleep(0.01)
        now = time.perf_counter()
        gaps.append(now - last)
        last = now
    thread.join()
    return out["ms"], max(gaps) * 1e3, out["frame"]


def main():
    strands = demo_groom()
    lo, hi = strands.bbox()
    centre = (lo + hi) / 2
    view = View(look_at(EYE * 0.6 + centre * 0.4, centre), demo_projection(), WIDTH, HEIGHT)
    lights = [Light.sun(SUN_DIRECTION, (1.0, 1.0, 1.0), SUN_RADIANCE)]
    hair = HairObject("demo", strands, 1)
    renderer = Renderer(gl_context.create_headless_context())
    renderer.render(hair, view, lights, Settings(timing=False))       # buffers and programs
    whole_ms, whole_gap, whole = timed(renderer, hair, view, lights, None)
    slices = Slices(0.04)
    sliced_ms, sliced_gap, sliced = timed(renderer, hair, view, lights, slices)
    same = np.array_equal(whole.color, sliced.color) and np.array_equal(whole.depth, sliced.depth)
    print(f"whole:  {whole_ms:8.0f} ms, longest tick gap {whole_gap:6.0f} ms")
    print(f"sliced: {sliced_ms:8.0f} ms, longest tick gap {sliced_gap:6.0f} ms, {slices.report()}")
    print(f"sliced / whole time {sliced_ms / whole_ms:.2f}; images identical: {same}")


if __name__ == "__main__":
    main()
