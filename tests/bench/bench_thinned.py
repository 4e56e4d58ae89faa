"""The thinned level of detail against every strand, the volume and auto, at 640x360:

(b) for the TressFX ponytail and bear (the file's own follow hairs, centimetres as the CLI
reads them), the camera placed so the hair's projected size is 40, 80, 160 and 320 px: the
frame time of every strand (lod="raster"), the thinned tier (its default share rule), the
volume and auto, each on a Renderer kept across the sizes (the viewport's case), warmed at
each size, then timed in turns (a b c d a b c d ...: a load that comes and goes hits all of
them), best of 3, wall clock around ``renderer.render``; and each one's mean FLIP against a
converged reference (quality_report's reference settings, 2x2 supersampled, downsampled, on
the hair's crop). Aim per size: auto at most 0.25x every strand's time at most 0.02 FLIP
above theirs (the report's FLIP_MARGIN), so far hair costs a quarter for an image as good.

(d) a 48-frame dolly of the ponytail (the demo groom without the shared data) from 2000 to
20 px projected, geometric steps, one kept Renderer per path: the mean FLIP between each
frame and the next for every strand and for auto. The full path's steps are what the motion
alone changes; a tier switch that pops shows as an auto step above them. Aim: no auto step
above 2x the full path's largest.

Run: ``.venv/bin/python tests/bench/bench_thinned.py [--only b|d] [--json F]`` (3 to 5 minutes
on a 2-core llvmpipe machine: every size is kept).
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np

from hair_preview.addon.formats import registry
from hair_preview.addon.formats.loading import load_strands, units_per_metre, y_up
from hair_preview.addon.gpu.gl_context import create_headless_context
from hair_preview.addon.groom import scalp_groom
from hair_preview.addon.jobs import render_job
from hair_preview.addon.jobs.quality_report import FLIP_MARGIN, at_distance, hair_crop, reference_settings, scaled
from hair_preview.addon.metrics import downsample, flip_implementation, image_error
from hair_preview.addon.render import HairObject, Renderer, Settings
from hair_preview.addon.render.lod import projected_size_px

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "shared", "data", "tressfx")
ASSETS = (("ponytail", "ponytail/ponytail.tfxproj"), ("bear", "bear/bear.tfxproj"))
WIDTH, HEIGHT = 640, 360
SIZES = (40, 80, 160, 320)
PATHS = ("raster", "thinned", "volume", "auto")
LABELS = {"raster": "every strand", "thinned": "thinned", "volume": "volume", "auto": "auto"}
REPEAT, SUPERSAMPLE = 3, 2
TIME_AIM = 0.25                   # auto's frame time over every strand's
DOLLY_FRAMES, DOLLY_FROM, DOLLY_TO = 48, 2000.0, 20.0
STEP_AIM = 2.0                    # auto's largest step over the full path's


class Scene:
    """One groom, framed the CLI's way, with its settings in the file's units."""

    def __init__(self, name, strands, kind=None):
        self.name, self.strands = name, strands
        self.hair = HairObject(name, strands, version=1)
        self.view = render_job.auto_view(strands, WIDTH, HEIGHT, y_up=bool(kind) and y_up(kind))
        self.settings = Settings() if kind is None else Settings().in_scene_units(units_per_metre(kind))

    def view_at(self, px: float):
        """The same camera direction, its distance set so the bounding sphere is ``px`` across:
        px = 2 s / sqrt(R^2 - 1) for R bounding radii away (lod.projected_size_px)."""
        s = abs(float(self.view.projection[1, 1])) * self.view.height / 2.0
        return at_distance(self.view, [self.hair], math.sqrt((2.0 * s / px) ** 2 + 1.0))


def tressfx_scene(name: str, relative: str):
    path = os.path.join(DATA, relative)
    if not os.path.isfile(path):
        print(f"{name} skipped: {os.path.normpath(path)} not found")
        return None
    return Scene(name, load_strands(path).strands, registry.detect(path))


def stage(obj: dict) -> str:
    """A report object's tier, "+band" where lod.py blends it with the volume (20-40 px)."""
    return obj["tier"] + ("+band" if obj["lod"] == "blend" else "")


def crop_flip(reference, color) -> float:
    """Mean FLIP on the hair's crop, as quality_report.run_report scores a row."""
    crop = hair_crop(reference, color)
    error, _ = image_error(reference[crop], color[crop])
    return error.mean_flip


def converged(gpu, scene: Scene, view, lights):
    renderer = Renderer(gpu)
    try:
        drawn = renderer.render([scene.hair], scaled(view, SUPERSAMPLE), lights,
                                reference_settings(scene.settings, gpu), read=("color",))
    finally:
        renderer.release()
    return downsample(drawn.color, SUPERSAMPLE)


def timed_in_turns(renderers: dict, scene: Scene, view, lights) -> dict:
    """{path: (best ms, the frame read after)}: every renderer warmed at this view, the timed
    frames in turns, then one more frame each with its colour read back."""
    best = {path: math.inf for path in renderers}
    frames = {}
    for path, renderer in renderers.items():
        renderer.render([scene.hair], view, lights, scene.settings.replace(lod=path))
    for _ in range(REPEAT):
        for path, renderer in renderers.items():
            start = time.perf_counter()
            renderer.render([scene.hair], view, lights, scene.settings.replace(lod=path))
            best[path] = min(best[path], (time.perf_counter() - start) * 1e3)
    for path, renderer in renderers.items():
        frames[path] = renderer.render([scene.hair], view, lights, scene.settings.replace(lod=path), read=("color",))
    return {path: (best[path], frames[path]) for path in renderers}


def size_row(gpu, renderers: dict, scene: Scene, px: float) -> dict:
    view = scene.view_at(px)
    lights = render_job.default_lights(view)
    reference = converged(gpu, scene, view, lights)
    row = {"target_px": px, "projected_px": round(projected_size_px(scene.strands, view), 2), "paths": {}}
    for path, (ms, frame) in timed_in_turns(renderers, scene, view, lights).items():
        obj = frame.report["objects"][0]
        row["paths"][path] = {"ms": round(ms, 2), "flip": round(crop_flip(reference, frame.color), 5),
                              "tier": stage(obj), "lod": obj["lod"], "share": obj["share"],
                              "drawn_segments": frame.report["drawn_segments"]}
    return row


def bench_sizes(gpu, scene: Scene) -> dict:
    renderers = {path: Renderer(gpu) for path in PATHS}
    try:
        rows = [size_row(gpu, renderers, scene, px) for px in SIZES]
    finally:
        for renderer in renderers.values():
            renderer.release()
    return {"asset": scene.name, "strands": scene.strands.strand_count, "segments": scene.strands.segment_count,
            "rows": rows}


def size_aim(row: dict) -> tuple:
    """(line, met) of auto against every strand at one size."""
    full, auto = row["paths"]["raster"], row["paths"]["auto"]
    ratio, extra = auto["ms"] / max(full["ms"], 1e-9), auto["flip"] - full["flip"]
    met = ratio <= TIME_AIM and extra <= FLIP_MARGIN
    return (f"  {row['target_px']:>4} px: auto {ratio:.3f}x every strand's time ({auto['ms']:.1f} / {full['ms']:.1f} ms) "
            f"at {extra:+.4f} FLIP ({auto['flip']:.4f} against {full['flip']:.4f}): aim auto <= {TIME_AIM:g}x every "
            f"strand's time at <= +{FLIP_MARGIN:g} FLIP: {'met' if met else 'missed'}"), met


def print_sizes(result: dict) -> None:
    print(f"\n{result['asset']}: {result['strands']} strands / {result['segments']} segments at {WIDTH}x{HEIGHT}, "
          f"best of {REPEAT} in turns; FLIP on the hair's crop against the {SUPERSAMPLE}x{SUPERSAMPLE} "
          f"supersampled reference")
    head = "".join(f" | {LABELS[p]:>20}" for p in PATHS)
    print(f"  {'size px':>9}{head} | {'auto tier, share':>20} | {'thinned share':>13}")
    for row in result["rows"]:
        cells = "".join(f" | {row['paths'][p]['ms']:10.1f} ms {row['paths'][p]['flip']:.4f}" for p in PATHS)
        auto, thin = row["paths"]["auto"], row["paths"]["thinned"]
        print(f"  {row['projected_px']:9.1f}{cells} | {auto['tier']:>12}, {auto['share']:6.4f} | {thin['share']:13.4f}")
    for row in result["rows"]:
        print(size_aim(row)[0])


def dolly_scene():
    scene = tressfx_scene(*ASSETS[0])
    if scene is None:
        print("dolly: the demo groom (20000 strands x 16 points, wavy) stands in for the ponytail")
        scene = Scene("demo groom", scalp_groom(20000, 16, "wavy", seed=1))
    return scene


def dolly_path(gpu, scene: Scene, path: str, sizes) -> dict:
    """Every frame of the dolly on one kept Renderer: the steps' FLIP, the tiers, the times."""
    renderer = Renderer(gpu)
    previous, steps, tiers, ms = None, [], [], []
    try:
        for px in sizes:
            view = scene.view_at(px)
            start = time.perf_counter()
            frame = renderer.render([scene.hair], view, render_job.default_lights(view),
                                    scene.settings.replace(lod=path), read=("color",))
            ms.append((time.perf_counter() - start) * 1e3)
            tiers.append(stage(frame.report["objects"][0]))
            if previous is not None:
                steps.append(round(crop_flip(previous, frame.color), 5))
            previous = frame.color
    finally:
        renderer.release()
    return {"steps": steps, "tiers": tiers, "mean_ms": round(float(np.mean(ms)), 2)}


def bench_dolly(gpu) -> dict:
    scene = dolly_scene()
    sizes = [DOLLY_FROM * (DOLLY_TO / DOLLY_FROM) ** (i / (DOLLY_FRAMES - 1)) for i in range(DOLLY_FRAMES)]
    out = {"asset": scene.name, "sizes_px": [round(s, 2) for s in sizes]}
    for path in ("raster", "auto"):
        out[path] = dolly_path(gpu, scene, path, sizes)
    return out


def print_dolly(result: dict) -> None:
    sizes = result["sizes_px"]
    print(f"\ndolly of the {result['asset']}: {len(sizes)} frames from {sizes[0]:.0f} to {sizes[-1]:.0f} px, "
          f"{100 * (sizes[0] / sizes[1] - 1):.1f}% per frame, mean FLIP between consecutive frames on their hair's crop")
    largest = {}
    for path in ("raster", "auto"):
        r = result[path]
        i = int(np.argmax(r["steps"]))
        largest[path] = r["steps"][i]
        print(f"  {LABELS[path]:>12}: largest step {r['steps'][i]:.4f} at {sizes[i]:.0f} -> {sizes[i + 1]:.0f} px "
              f"({r['tiers'][i]} -> {r['tiers'][i + 1]}), median step {float(np.median(r['steps'])):.4f}, "
              f"{r['mean_ms']:.0f} ms a frame on average")
    switches = [f"{sizes[i + 1]:.0f} px {a} -> {b}" for i, (a, b) in
                enumerate(zip(result["auto"]["tiers"], result["auto"]["tiers"][1:])) if a != b]
    print(f"  auto's tier switches: {', '.join(switches) or 'none'}")
    excess = np.asarray(result["auto"]["steps"]) - result["raster"]["steps"]
    i = int(np.argmax(excess))
    print(f"  auto's largest step over the full path's same step: {excess[i]:+.4f} at {sizes[i]:.0f} -> "
          f"{sizes[i + 1]:.0f} px (the motion's own change taken out)")
    ratio = largest["auto"] / max(largest["raster"], 1e-9)
    print(f"  aim no auto step above {STEP_AIM:g}x the full path's largest step: "
          f"{'met' if ratio <= STEP_AIM else 'missed'} ({largest['auto']:.4f} / {largest['raster']:.4f} = {ratio:.2f}x)")


def main(argv) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("b", "d"), help="the sizes (b) or the dolly (d) alone")
    parser.add_argument("--json", help="write the raw numbers here too")
    args = parser.parse_args(argv)
    gpu = create_headless_context()
    out = {"renderer": gpu.renderer, "flip": flip_implementation(), "size": [WIDTH, HEIGHT], "assets": []}
    if args.only in (None, "b"):
        for name, relative in ASSETS:
            scene = tressfx_scene(name, relative)
            if scene is not None:
                out["assets"].append(bench_sizes(gpu, scene))
                print_sizes(out["assets"][-1])
    if args.only in (None, "d"):
        out["dolly"] = bench_dolly(gpu)
        print_dolly(out["dolly"])
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(out, handle, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
