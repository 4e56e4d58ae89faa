"""ShortCut against the per-pixel linked lists, in one run: both against the same reference (the
report's: 2x2 supersampled, lists sorting MAX_SORTED_FRAGMENTS with the PCF kernel, none
dropped; addon/jobs/quality_report.reference_settings), mean FLIP on the hair's crop as the
report scores it, and frame time as the ratio shortcut / lists, the two timed in turns (a b a b
..., best of ``--repeat``, ctx.finish() after each) so a load that comes and goes hits both;
the GPU time per pass of each one's best frame. The aims: ShortCut within 0.02 mean FLIP of the
lists and faster than them.

Scenes: the demo groom (``make demo``: 20k wavy strands x 16 points, seed 1, the demo camera
and sun as tests/bench/bench_renderer.py rebuilds them), the TressFX ponytail at 28 follow
hairs and TestHair1, both framed and lit as ``hair_preview render`` frames a TressFX file
(front view, the default sun, lengths in centimetres). Sizes: 1280x720 unless ``--size``
(repeatable). Times are wall clock on whatever GL the machine has (llvmpipe without a GPU):
compare the ratios.

Run: ``.venv/bin/python tests/bench/bench_shortcut.py [--repeat N] [--layers K] [--only NAME]
[--size WxH]``.
"""
import argparse
import os
import sys
import time

import numpy as np

from bench_renderer import EYE, HEIGHT, SUN_DIRECTION, SUN_RADIANCE, WIDTH, demo_groom, demo_projection, look_at
from hair_preview.addon.jobs import render_job
from hair_preview.addon.jobs.quality_report import (FLIP_MARGIN, QUICK_SUPERSAMPLE as REFERENCE_FACTOR, hair_crop,
                                                   reference_settings, scaled)
from hair_preview.addon.formats.loading import load_strands, units_per_metre
from hair_preview.addon.metrics import downsample, image_error
from hair_preview.addon.render import HairObject, Light, Renderer, Settings, View
from hair_preview.addon.gpu.gl_context import as_gpu_context

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data", "tressfx")


def demo_scene(width, height):
    strands = demo_groom()
    center = np.mean(strands.bbox(), axis=0)
    view = View(look_at(EYE, center), demo_projection(), width, height)
    return strands, view, [Light.sun(SUN_DIRECTION, intensity=SUN_RADIANCE)], Settings()


def tressfx_scene(project, width, height, follow=None):
    loaded = load_strands(os.path.join(DATA, project), follow=follow)
    view = render_job.auto_view(loaded.strands, width, height, y_up=True)
    return (loaded.strands, view, render_job.default_lights(view),
            Settings().in_scene_units(units_per_metre(loaded.kind)))


SCENES = {
    "demo": demo_scene,
    "ponytail": lambda w, h: tressfx_scene("ponytail/ponytail.tfxproj", w, h, follow=28),
    "testhair1": lambda w, h: tressfx_scene("testhair1/TestHair1.tfxproj", w, h),
}


def paired(gpu, hair, view, lights, configs: dict, repeat: int) -> dict:
    """{mode: (best ms, that frame's GPU ms per pass, a frame read back)}: a warm renderer each,
    their frames timed in turns."""
    renderers = {mode: Renderer(gpu) for mode in configs}
    best = {mode: (float("inf"), {}) for mode in configs}
    try:
        for mode, renderer in renderers.items():
            renderer.render(hair, view, lights, configs[mode])
        gpu.ctx.finish()
        for _ in range(repeat):
            for mode, renderer in renderers.items():
                start = time.perf_counter()
                frame = renderer.render(hair, view, lights, configs[mode])
                gpu.ctx.finish()
                ms = (time.perf_counter() - start) * 1e3
                if ms < best[mode][0]:
                    best[mode] = (ms, {p["name"]: round(p["gpu_ms"], 1) for p in frame.report["passes"]
                                       if p["ran"] and p.get("gpu_ms") is not None})
        return {mode: (*best[mode], renderers[mode].render(hair, view, lights, configs[mode],
                                                           read=("color", "fragments")))
                for mode in configs}
    finally:
        for renderer in renderers.values():
            renderer.release()


def reference(gpu, hair, view, lights, settings):
    """The report's reference frame (2x2 supersampled, its exact settings) at ``view``'s size."""
    renderer = Renderer(gpu)
    try:
        exact = reference_settings(settings.replace(lod="raster"), gpu)
        drawn = renderer.render(hair, scaled(view, REFERENCE_FACTOR), lights, exact, read=("color",))
        return downsample(drawn.color, REFERENCE_FACTOR)
    finally:
        renderer.release()


def flip_against(ref, test) -> float:
    crop = hair_crop(ref, test)
    return image_error(ref[crop], test[crop])[0].mean_flip


def compare(name, size, repeat, layers):
    strands, view, lights, settings = SCENES[name](*size)
    hair = HairObject(name, strands, version=1)
    gpu = as_gpu_context(None)
    configs = {"lists": settings.replace(oit_technique="lists"),
               "shortcut": settings.replace(oit_technique="shortcut", shortcut_layers=layers)}
    results = paired(gpu, hair, view, lights, configs, repeat)
    ref = reference(gpu, hair, view, lights, settings)
    (lists_ms, lists_passes, lists), (short_ms, short_passes, short) = results["lists"], results["shortcut"]
    assert short.report["mode"] == "shortcut", short.report["mode"]
    fragments = lists.aovs["fragments"]
    stats = lists.report.get("fragment_lists", {})
    flips = {mode: flip_against(ref, frame.color) for mode, (_, _, frame) in results.items()}
    ratio = short_ms / lists_ms
    close = flips["shortcut"] <= flips["lists"] + FLIP_MARGIN
    print(f"{name}: {strands.strand_count} strands, {strands.segment_count} segments, {size[0]}x{size[1]}, "
          f"fragments per hair pixel mean {fragments[fragments > 0].mean():.1f} max {fragments.max():.0f}\n"
          f"  lists    {lists_ms:8.0f} ms  {lists_passes}  {stats.get('fragments', 0)} fragments in "
          f"{stats.get('tiles', 1)} tile(s)\n"
          f"  shortcut {short_ms:8.0f} ms  {short_passes}  K={layers}, "
          f"{short.report['shortcut']['bytes'] / 2**20:.1f} MiB\n"
          f"  mean FLIP against the reference: lists {flips['lists']:.4f}, shortcut {flips['shortcut']:.4f}; "
          f"shortcut vs lists {flip_against(lists.color, short.color):.4f}\n"
          f"  shortcut/lists time {ratio:.2f}x ({1 / ratio:.2f}x as fast; aim > 1): {'met' if ratio < 1 else 'missed'}; "
          f"FLIP {flips['shortcut'] - flips['lists']:+.4f} from the lists' (aim <= {FLIP_MARGIN}): "
          f"{'met' if close else 'missed'}", flush=True)


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--layers", type=int, default=Settings.shortcut_layers)
    parser.add_argument("--only", choices=sorted(SCENES), action="append")
    parser.add_argument("--size", action="append", type=lambda text: tuple(int(v) for v in text.split("x")))
    args = parser.parse_args(argv)
    for size in args.size or [(WIDTH, HEIGHT)]:
        for name in args.only or SCENES:
            compare(name, size, max(args.repeat, 1), args.layers)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
