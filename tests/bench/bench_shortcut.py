"""ShortCut against the per-pixel linked lists at 1280×720, in one run: frame time (ratio
shortcut / lists) and image error of ShortCut against the lists (mean FLIP of both over black,
sRGB; mean on hair pixels; max |difference| of the linear premultiplied RGBA). The lists sort
only their 8 nearest and blend the rest in list order, so both are also compared with the lists
sorting 32 (MAX_SORTED_FRAGMENTS), nearer the exact depth order.

Scenes: the demo groom (``make demo``: 20k wavy strands × 16 points, seed 1, the demo camera
and sun as tests/bench/bench_renderer.py rebuilds them), the TressFX ponytail at 28 follow
hairs and TestHair1, both framed and lit as ``hair_preview render`` frames a TressFX file
(front view, the default sun, lengths in centimetres). Each mode: one Renderer, a warm-up
frame, then the best of ``--repeat`` frames (no readback, ctx.finish()); the image is one more
frame read back. Times are wall clock on whatever GL the machine has (llvmpipe without a
GPU): compare the ratios.

Run: ``.venv/bin/python tests/bench/bench_shortcut.py [--repeat N] [--layers K] [--only NAME]``.
"""
import argparse
import os
import sys
import time

import numpy as np

from bench_renderer import EYE, HEIGHT, SUN_DIRECTION, SUN_RADIANCE, WIDTH, demo_groom, demo_projection, look_at
from hair_preview.addon.jobs import render_job
from hair_preview.addon.formats.loading import load_strands, units_per_metre
from hair_preview.addon.metrics import flip_map
from hair_preview.addon.render import HairObject, Light, Renderer, Settings, View
from hair_preview.addon.gpu.gl_context import as_gpu_context
from hair_preview.addon.render.settings import MAX_SORTED_FRAGMENTS

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data", "tressfx")


def demo_scene():
    strands = demo_groom()
    center = np.mean(strands.bbox(), axis=0)
    view = View(look_at(EYE, center), demo_projection(), WIDTH, HEIGHT)
    return strands, view, [Light.sun(SUN_DIRECTION, intensity=SUN_RADIANCE)], Settings()


def tressfx_scene(project, follow=None):
    loaded = load_strands(os.path.join(DATA, project), follow=follow)
    view = render_job.auto_view(loaded.strands, WIDTH, HEIGHT, y_up=True)
    return (loaded.strands, view, render_job.default_lights(view),
            Settings().in_scene_units(units_per_metre(loaded.kind)))


SCENES = {
    "demo": demo_scene,
    "ponytail": lambda: tressfx_scene("ponytail/ponytail.tfxproj", follow=28),
    "testhair1": lambda: tressfx_scene("testhair1/TestHair1.tfxproj"),
}


def timed(renderer, hair, view, lights, settings, repeat):
    """Best frame time (ms) after a warm-up, then one frame read back."""
    ctx = renderer.gpu.ctx
    renderer.render(hair, view, lights, settings)
    ctx.finish()
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        renderer.render(hair, view, lights, settings)
        ctx.finish()
        best = min(best, (time.perf_counter() - start) * 1e3)
    return best, renderer.render(hair, view, lights, settings, read=("color", "fragments"))


def compare(name, repeat, layers):
    strands, view, lights, settings = SCENES[name]()
    hair = HairObject(name, strands, version=1)
    gpu = as_gpu_context(None)
    results = {}
    for mode in ("lists", "shortcut"):
        renderer = Renderer(gpu)
        try:
            results[mode] = timed(renderer, hair, view, lights,
                                  settings.replace(oit_technique=mode, shortcut_layers=layers), repeat)
        finally:
            renderer.release()
    renderer = Renderer(gpu)
    try:
        exact = renderer.render(hair, view, lights, settings.replace(sorted_fragments=MAX_SORTED_FRAGMENTS),
                                read=("color",))
    finally:
        renderer.release()
    (lists_ms, lists), (short_ms, short) = results["lists"], results["shortcut"]
    assert short.report["mode"] == "shortcut", short.report["mode"]
    fragments = lists.aovs["fragments"]
    stats = lists.report.get("fragment_lists", {})
    print(f"{name}: {strands.strand_count} strands, {strands.segment_count} segments, {WIDTH}x{HEIGHT}, "
          f"fragments per hair pixel mean {fragments[fragments > 0].mean():.1f} max {fragments.max():.0f}\n"
          f"  lists {lists_ms:8.0f} ms   shortcut (K={layers}) {short_ms:8.0f} ms   shortcut/lists "
          f"{short_ms / lists_ms:5.2f}x   ShortCut memory {short.report['shortcut']['bytes'] / 2**20:.1f} MiB; "
          f"lists {stats.get('fragments', 0)} fragments in {stats.get('tiles', 1)} tile(s)\n"
          f"  shortcut vs lists:         {errors(lists.color, short.color)}\n"
          f"  shortcut vs lists sort 32: {errors(exact.color, short.color)}\n"
          f"  lists vs lists sort 32:    {errors(exact.color, lists.color)}", flush=True)


def errors(reference, test) -> str:
    error = flip_map(reference, test, background=(0.0, 0.0, 0.0))
    mean_flip = float(error.mean())
    hair_px = (reference[..., 3] > 0.01) | (test[..., 3] > 0.01)
    diff = np.abs(reference - test)
    return (f"FLIP mean {mean_flip:.4f} (hair pixels {error[hair_px].mean():.4f}), max |diff| {diff.max():.4f}, "
            f"mean |diff| {diff.mean():.5f} (hair pixels {diff[hair_px].mean():.4f})")


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--layers", type=int, default=Settings.shortcut_layers)
    parser.add_argument("--only", choices=sorted(SCENES), action="append")
    args = parser.parse_args(argv)
    for name in args.only or SCENES:
        compare(name, max(args.repeat, 1), args.layers)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
