"""Benchmarks for hair in and out (issue 2), each a ratio against a peer
measured in the same run:

(a) Curves → StrandSet, 100k strands × 16 points, vs numpy copying the same bytes;
(b) .hair export of the bear with 4 follow hairs per guide vs numpy writing the
    same arrays raw;
(c) our .hair export of a Curves object vs Blender's Alembic export of it.

Run: ``make bench`` (or ``.venv/bin/python tests/bench/bench_io.py``).
"""
import os
import sys
import tempfile
import time

import bpy
import numpy as np

from hair_preview.addon.blender import hair_export, hair_io
from hair_preview.addon.groom import scalp_groom
from hair_preview.exporters import hair_format, tressfx

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data", "tressfx")


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def report(label, ours, peer, peer_name, aim):
    ratio = ours / peer
    print(f"{label}: ours {ours * 1e3:.1f} ms, {peer_name} {peer * 1e3:.1f} ms, ratio {ratio:.2f}x (aim {aim})")
    return ratio


def bench_curves_read(tmp):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    groom = scalp_groom(100_000, 16, "wavy", seed=1)
    obj = hair_io.add_curves_object(groom, "Hair")
    depsgraph = bpy.context.evaluated_depsgraph_get()
    hair_io.object_to_strands(obj, depsgraph)
    ours = best_of(lambda: hair_io.object_to_strands(obj, depsgraph))
    same = [groom.points, groom.thickness, groom.color, groom.offsets]
    peer = best_of(lambda: [np.copy(a) for a in same])
    report("(a) Curves -> StrandSet 100k x 16", ours, peer, "numpy copy of the same bytes", "<= 3x")
    return obj


def bench_bear_export(tmp):
    path = os.path.join(DATA, "bear", "bear.tfxproj")
    if not os.path.exists(path):
        print("(b) skipped: shared bear asset not found")
        return
    bear = tressfx.merged(path, follow=4)
    out = os.path.join(tmp, "bear.hair")
    raw = os.path.join(tmp, "bear.raw")

    def numpy_raw():
        with open(raw, "wb") as handle:
            for a in (bear.points, bear.thickness):
                if a is not None:
                    a.tofile(handle)

    ours = best_of(lambda: hair_format.write(out, bear))
    peer = best_of(numpy_raw)
    report(f"(b) bear .hair export, {bear.strand_count} strands / {bear.point_count} points",
           ours, peer, "numpy raw write", "<= 1.5x")


def bench_against_alembic(tmp, obj):
    for o in bpy.context.view_layer.objects:
        o.select_set(o == obj)
    bpy.context.view_layer.objects.active = obj
    ours_path, abc_path = os.path.join(tmp, "ours.hair"), os.path.join(tmp, "peer.abc")
    ours = best_of(lambda: hair_export.export_hair(ours_path, [obj]), 3)
    peer = best_of(lambda: bpy.ops.wm.alembic_export(filepath=abc_path, selected=True, start=1, end=1), 3)
    report("(c) Curves object export, 100k x 16", ours, peer, "Blender Alembic export", "< 1x")


def main():
    with tempfile.TemporaryDirectory() as tmp:
        obj = bench_curves_read(tmp)
        bench_against_alembic(tmp, obj)
        bench_bear_export(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
