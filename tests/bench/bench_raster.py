"""Raster frame time by transparency mode against Blender's engines and the rasterizer's floor
(issue 12), with each shortcut's image error.

Scenes at 1280x720: the demo groom (20k strands x 16 points, the demo's camera) and the TressFX
ponytail at 28 follow hairs per guide (~137k strands). Modes: full quality (``lists``:
per-pixel linked lists, deferred shading, coverage AA, shadows), ``shortcut`` (ShortCut, K
layers) and ``opaque``; each timed on a kept Renderer after a warm-up frame (the viewport's
case: buffers and programs kept), best of ``--repeat``. Peers in the same process, each after
a warm-up: EEVEE's one-sample F12, Workbench (AA off), and the floor -- an instanced one-pixel
quad per segment with Kajiya-Kay from one light and nothing else (shaders/floor_quad.*).
The volume (the far level of detail) is timed on the same close camera. Errors: shortcut and
the volume against lists, and deferred lists against every fragment shaded at build, as
mean FLIP over black and max |difference| (addon.metrics). The bear at 19 follow hairs, auto-framed, is
rendered once to show no fragment is dropped.

Aims: lists >= 10x faster than EEVEE and >= 3x faster than Workbench on the demo; shortcut
>= 2x faster than lists at mean FLIP <= 0.02 against it; opaque <= 2x the floor.

``--aa`` adds the coverage AA variants (the half-pixel pad, the analytic quad as wide as the
strand, none) against the demo frame supersampled 2x2.

Run: ``make bench`` or ``.venv/bin/python tests/bench/bench_raster.py [--repeat N] [--json F] [--aa]``.
"""
import argparse
import json
import math
import os
import sys
import time

import bpy
import moderngl
import numpy as np

from hair_preview.addon.axes import Y_UP_TO_Z_UP, scaled  # noqa: E402
from hair_preview.addon.blender import hair_io  # noqa: E402
from hair_preview.addon.blender.scene_builder import build_demo_scene  # noqa: E402
from hair_preview.addon.blender.scene_view import camera_view, scene_lights  # noqa: E402
from hair_preview.addon.metrics import image_error as measured_error  # noqa: E402
from hair_preview.addon.render import HairObject, Renderer, View  # noqa: E402
from hair_preview.addon.gpu.gl_context import create_headless_context  # noqa: E402
from hair_preview.addon.render.settings import Settings  # noqa: E402
from hair_preview.addon.strands import concatenate  # noqa: E402
from hair_preview.addon.formats import tressfx  # noqa: E402

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data", "tressfx")
SHADERS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "shaders")
WIDTH, HEIGHT = 1280, 720
BLACK = (0.0, 0.0, 0.0)         # the errors' background (the closing notes' figures)


def image_error(reference, test) -> dict:
    """Mean FLIP over black and the largest |difference| of a premultiplied channel."""
    error, _ = measured_error(reference, test, background=BLACK)
    return {"mean_flip": round(error.mean_flip, 4),
            "max_abs": round(float(np.max(np.abs(np.asarray(reference, np.float64) - test))), 4)}
MODES = {"lists": Settings(), "shortcut": Settings(oit_technique="shortcut"), "opaque": Settings(oit_technique="opaque"),
         "volume": Settings(lod="volume")}
SHADED_AT_BUILD = Settings(deferred_shading=False)


def best_of(fn, repeat: int) -> float:
    fn()
    best = math.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def blender_engine_time(scene, engine: str, repeat: int) -> float:
    scene.render.engine = engine
    if engine == "BLENDER_EEVEE" or engine == "BLENDER_EEVEE_NEXT":
        scene.eevee.taa_render_samples = 1
    else:
        scene.display.render_aa = "OFF"
    return best_of(lambda: bpy.ops.render.render(write_still=False), repeat)


class FloorQuads:
    """One instanced quad per segment, one pixel wide, depth-tested, shaded by one light."""

    def __init__(self, ctx, strands, view: View):
        self.ctx = ctx
        with open(os.path.join(SHADERS, "floor_quad.vert")) as v, open(os.path.join(SHADERS, "floor_quad.frag")) as f:
            self.program = ctx.program(vertex_shader=v.read(), fragment_shader=f.read())
        starts = np.delete(np.arange(strands.point_count - 1), strands.offsets[1:-1] - 1)
        pairs = np.concatenate([strands.points[starts], strands.points[starts + 1]], axis=1).astype("f4")
        self.segments = len(pairs)
        self.buffer = ctx.buffer(pairs.tobytes())
        self.vao = ctx.vertex_array(self.program, [(self.buffer, "3f 3f/i", "a", "b")])
        self.color = ctx.texture((view.width, view.height), 4, dtype="f1")
        self.depth = ctx.depth_renderbuffer((view.width, view.height))
        self.fbo = ctx.framebuffer([self.color], self.depth)
        self.program["view_projection"].write(np.asarray(view.view_projection, "f4").T.tobytes())
        self.program["eye"].value = tuple(float(x) for x in view.camera_position)
        self.program["viewport"].value = (float(view.width), float(view.height))
        self.program["light"].value = (0.27, 0.53, 0.8)
        self.program["color"].value = (0.35, 0.22, 0.12)

    def draw(self):
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.vao.render(moderngl.TRIANGLES, vertices=6, instances=self.segments)
        self.ctx.finish()

    def release(self):
        for res in (self.vao, self.buffer, self.fbo, self.color, self.depth, self.program):
            res.release()


def ponytail_scene():
    """The ponytail as a Curves object (Z up, metres) framed by a camera."""
    build_demo_scene(10, 2)
    for obj in list(bpy.data.objects):
        if obj.type in ("CURVES", "MESH"):
            bpy.data.objects.remove(obj)
    strands = tressfx_strands("ponytail", "ponytail.tfxproj", 28)
    hair_io.add_curves_object(strands, "Ponytail")
    lo, hi = strands.bbox()
    center, radius = (lo + hi) / 2.0, float(np.linalg.norm(hi - lo)) / 2.0
    camera = bpy.context.scene.camera
    camera.data.sensor_fit = "VERTICAL"
    camera.data.angle = math.radians(40.0)
    camera.location = (center[0], center[1] - radius / math.sin(math.radians(20.0)) * 1.05, center[2])
    camera.rotation_euler = (math.radians(90.0), 0.0, 0.0)


def tressfx_strands(folder: str, project: str, follow: int):
    groups = tressfx.read_tfxproj(os.path.join(DATA, folder, project), follow=follow)
    strands = concatenate(groups).transformed(scaled(Y_UP_TO_Z_UP, 0.01))
    strands.thickness = np.full(strands.point_count, 2e-4, np.float32)
    return strands


def scene_inputs(label: str) -> tuple:
    """(strands, view, lights, HairObject) of the open scene's first hair object from its camera
    at WIDTH x HEIGHT."""
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = WIDTH, HEIGHT, 100
    depsgraph = bpy.context.evaluated_depsgraph_get()
    strands = hair_io.object_to_strands(hair_io.hair_objects(scene)[0], depsgraph)
    view = camera_view(scene, scene.camera, WIDTH, HEIGHT, depsgraph)
    lo, hi = strands.bbox()
    lights = scene_lights(scene, depsgraph, (lo + hi) / 2.0)
    return strands, view, lights, HairObject(label, strands, version=1)


def bench_scene(label: str, ctx, repeat: int) -> dict:
    scene = bpy.context.scene
    strands, view, lights, hair = scene_inputs(label)
    row = {"scene": label, "strands": strands.strand_count, "segments": strands.segment_count, "modes": {}}
    images = {}
    for mode, settings in [*MODES.items(), ("lists, shaded at build", SHADED_AT_BUILD)]:
        renderer = Renderer(ctx)
        seconds = best_of(lambda: renderer.render([hair], view, lights, settings), repeat)
        frame = renderer.render([hair], view, lights, settings, read=("color",))
        report = frame.report
        images[mode] = frame.color
        row["modes"][mode] = {"ms": round(seconds * 1e3, 1), "passes": {p["name"]: round(p.get("gpu_ms", 0.0), 1)
                                                                         for p in report["passes"] if p["ran"]},
                              "fragment_lists": report.get("fragment_lists"), "shortcut": report.get("shortcut"),
                              "shading": report.get("fragment_shading")}
        renderer.release()
    floor = FloorQuads(ctx.ctx, strands, view)
    row["floor_ms"] = round(best_of(floor.draw, repeat) * 1e3, 1)
    floor.release()
    row["eevee_ms"] = round(blender_engine_time(scene, engine_name("EEVEE"), repeat) * 1e3, 1)
    row["workbench_ms"] = round(blender_engine_time(scene, "BLENDER_WORKBENCH", repeat) * 1e3, 1)
    row["errors"] = {"shortcut vs lists": image_error(images["lists"], images["shortcut"]),
                     "volume vs lists": image_error(images["lists"], images["volume"]),
                     "deferred lists vs shaded at build": image_error(images["lists, shaded at build"],
                                                                      images["lists"])}
    return row


AA_VARIANTS = {"pad 1 px": Settings(aa_pad_px=1.0), "pad 0.5 px (default)": Settings(),
               "pad 0 (analytic coverage on a max(width, 1 px) quad)": Settings(aa_pad_px=0.0),
               "no coverage AA": Settings(coverage_aa=False)}


def coverage_aa_sweep(ctx, repeat: int) -> list:
    """The demo frame's coverage AA variants against the 2x2-supersampled pad-1 frame: time,
    fragments, mean FLIP and max |difference| (the choice of Settings.aa_pad_px)."""
    scene = bpy.context.scene
    depsgraph = bpy.context.evaluated_depsgraph_get()
    strands = hair_io.object_to_strands(hair_io.hair_objects(scene)[0], depsgraph)
    lo, hi = strands.bbox()
    lights = scene_lights(scene, depsgraph, (lo + hi) / 2.0)
    hair = HairObject("demo", strands, version=1)

    def frame(width, height, settings):
        view = camera_view(scene, scene.camera, width, height, depsgraph)
        renderer = Renderer(ctx)
        seconds = best_of(lambda: renderer.render([hair], view, lights, settings), repeat)
        drawn = renderer.render([hair], view, lights, settings, read=("color",))
        renderer.release()
        return drawn, seconds

    reference, _ = frame(2 * WIDTH, 2 * HEIGHT, Settings(aa_pad_px=1.0))
    reference = reference.color.reshape(HEIGHT, 2, WIDTH, 2, 4).mean(axis=(1, 3))
    rows = []
    for name, settings in AA_VARIANTS.items():
        drawn, seconds = frame(WIDTH, HEIGHT, settings)
        rows.append({"variant": name, "ms": round(seconds * 1e3, 1),
                     "fragments": (drawn.report.get("fragment_lists") or {}).get("fragments"),
                     **image_error(reference, drawn.color)})
    return rows


def engine_name(kind: str) -> str:
    items = {e.identifier for e in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in items else "BLENDER_EEVEE"


def dropped_check(ctx) -> dict:
    strands = tressfx_strands("bear", "bear.tfxproj", 19)
    lo, hi = strands.bbox()
    view = View.frame_bbox(lo, hi, WIDTH, HEIGHT)
    renderer = Renderer(ctx)
    frame = renderer.render([HairObject("bear", strands, 1)], view, [], Settings())
    renderer.release()
    return {"scene": "bear, 19 follow hairs", "strands": strands.strand_count,
            "fragment_lists": frame.report.get("fragment_lists")}


def verdicts(row: dict) -> list:
    m = row["modes"]
    lists, shortcut, opaque = m["lists"]["ms"], m["shortcut"]["ms"], m["opaque"]["ms"]
    flip = row["errors"]["shortcut vs lists"]["mean_flip"]
    checks = [(f"lists {row['eevee_ms'] / lists:.2f}x faster than EEVEE (aim >= 10)", row["eevee_ms"] / lists >= 10),
              (f"lists {row['workbench_ms'] / lists:.2f}x faster than Workbench (aim >= 3)",
               row["workbench_ms"] / lists >= 3),
              (f"shortcut {lists / shortcut:.2f}x faster than lists at mean FLIP {flip} (aim >= 2 at <= 0.02)",
               lists / shortcut >= 2 and flip <= 0.02),
              (f"opaque {opaque / row['floor_ms']:.2f}x the floor (aim <= 2)", opaque / row["floor_ms"] <= 2)]
    volume = m["volume"]["ms"]
    return [f"  {text}: {'met' if ok else 'missed'}" for text, ok in checks] + [
        f"  volume (the far LoD, on this close camera) {row['eevee_ms'] / volume:.1f}x faster than EEVEE, "
        f"{row['workbench_ms'] / volume:.1f}x than Workbench, at mean FLIP "
        f"{row['errors']['volume vs lists']['mean_flip']} against lists"]


def print_row(row: dict) -> None:
    print(f"{row['scene']}: {row['strands']} strands / {row['segments']} segments at {WIDTH}x{HEIGHT}")
    print(f"  EEVEE 1 sample {row['eevee_ms']:.0f} ms, Workbench {row['workbench_ms']:.0f} ms, "
          f"floor (1-px instanced quads) {row['floor_ms']:.0f} ms")
    for mode, r in row["modes"].items():
        extra = r["fragment_lists"] or r["shortcut"] or {}
        keep = {k: extra[k] for k in ("fragments", "dropped", "tiles", "layers", "bytes") if k in extra}
        print(f"  {mode:>24}: {r['ms']:8.0f} ms  {r['passes']}  {keep}")
    for name, error in row["errors"].items():
        print(f"  error, {name}: mean FLIP {error['mean_flip']}, max |diff| {error['max_abs']}")


def main(argv) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--json", help="write the rows here too")
    parser.add_argument("--aa", action="store_true", help="also sweep the coverage AA variants on the demo")
    args = parser.parse_args(argv)
    ctx = create_headless_context()
    rows = []
    build_demo_scene(20000, 16, "wavy", 1)
    rows.append(bench_scene("demo groom", ctx, args.repeat))
    print_row(rows[-1])
    print("\n".join(verdicts(rows[-1])))
    if args.aa:
        print("coverage AA on the demo frame against its 2x2-supersampled pad-1 frame:")
        for row in coverage_aa_sweep(ctx, args.repeat):
            print(f"  {row['variant']:>52}: {row['ms']:7.0f} ms, {row['fragments']} fragments, "
                  f"mean FLIP {row['mean_flip']}, max |diff| {row['max_abs']}")
            rows.append(row)
    if os.path.isdir(DATA):
        ponytail_scene()
        rows.append(bench_scene("ponytail, 28 follow hairs per guide", ctx, args.repeat))
        print_row(rows[-1])
        print("\n".join(verdicts(rows[-1])))
        bear = dropped_check(ctx)
        print(f"{bear['scene']}: {bear['strands']} strands, fragment lists {bear['fragment_lists']}")
        rows.append(bear)
    else:
        print("ponytail and bear skipped: shared TressFX data not found")
    if args.json:
        with open(args.json, "w") as out:
            json.dump(rows, out, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
