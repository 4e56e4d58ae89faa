"""The scene's meshes in headless frames (issue 24): the demo frame (20k strands x 16 points,
the demo's camera, 1280x720) with its head (Scalp and Neck) against the hair alone, what each
shadow direction costs (hair on the meshes, meshes on the hair), and EEVEE and Workbench
rendering the same scene -- head and hair -- in the same process.

Each frame is timed on a kept Renderer after a warm-up frame (the regression run's case: a
renderer kept over its frames, the meshes given each frame unversioned, as ``regress`` reads
them at every frame), best of ``--repeat``, the images read back as ``render`` does.

Run: ``make bench`` or ``.venv/bin/python tests/bench/bench_meshes.py [--repeat N] [--json F]``.
"""
import argparse
import json
import sys

import bpy

from hair_preview.addon.blender.mesh_io import scene_meshes  # noqa: E402
from hair_preview.addon.blender.scene_builder import build_demo_scene  # noqa: E402
from hair_preview.addon.gpu.gl_context import create_headless_context  # noqa: E402
from hair_preview.addon.render import Renderer  # noqa: E402
from hair_preview.addon.render.settings import Settings  # noqa: E402
from bench_raster import HEIGHT, WIDTH, best_of, blender_engine_time, scene_inputs  # noqa: E402

CASES = {
    "hair alone (--no-meshes)": (False, {}),
    "with the head, shadows both ways": (True, {}),
    "with the head, no hair shadow on it": (True, {"hair_shadow_on_meshes": False}),
    "with the head, it casts no shadow": (True, {"meshes_cast_shadows": False}),
    "with the head, no mesh shadows": (True, {"hair_shadow_on_meshes": False, "meshes_cast_shadows": False}),
}


def main(argv) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    build_demo_scene(20000, 16)
    scene = bpy.context.scene
    depsgraph = bpy.context.evaluated_depsgraph_get()
    strands, view, lights, hair = scene_inputs("Hair")
    read_s = best_of(lambda: scene_meshes(scene, depsgraph), args.repeat)
    meshes = scene_meshes(scene, depsgraph)
    gpu = create_headless_context()
    rows = {}
    for label, (with_meshes, knobs) in CASES.items():
        renderer = Renderer(gpu)
        settings = Settings(**knobs)
        given = meshes if with_meshes else []
        seconds = best_of(lambda: renderer.render(hair, view, lights, settings, read=("color", "depth"),
                                                  meshes=given), args.repeat)
        report = renderer.render(hair, view, lights, settings, meshes=given).report
        passes = {p["name"]: p["gpu_ms"] for p in report["passes"] if p["ran"] and p["name"].startswith("mesh")}
        rows[label] = {"ms": round(seconds * 1e3, 1), "mesh_passes_gpu_ms": passes}
        renderer.release()
    peers = {engine: round(blender_engine_time(scene, engine, args.repeat) * 1e3, 1)
             for engine in (_eevee(), "BLENDER_WORKBENCH")}
    alone = rows["hair alone (--no-meshes)"]["ms"]
    head = rows["with the head, shadows both ways"]["ms"]
    print(f"demo frame {WIDTH}x{HEIGHT}, {strands.strand_count} strands, meshes "
          f"{', '.join(f'{m.key} ({m.triangle_count} triangles)' for m in meshes)}; reading them: {read_s * 1e3:.1f} ms")
    for label, row in rows.items():
        print(f"- {label}: {row['ms']} ms ({row['ms'] / alone:.2f}x the hair alone); mesh passes (GPU ms) "
              f"{row['mesh_passes_gpu_ms'] or 'none'}")
    for engine, ms in peers.items():
        print(f"- {engine} of the same scene: {ms} ms, {ms / head:.2f}x the frame with the head")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump({"rows": rows, "peers_ms": peers, "read_meshes_ms": round(read_s * 1e3, 2)}, handle, indent=2)
    return 0


def _eevee() -> str:
    engines = {item.identifier for item in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in engines else "BLENDER_EEVEE"


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
