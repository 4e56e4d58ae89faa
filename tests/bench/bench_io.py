"""Benchmarks for hair in and out (issue 2), each a ratio against a peer
measured in the same run:

(a) Curves → StrandSet, 100k strands × 16 points, vs numpy copying the same bytes;
(b) .hair export of the bear with 4 follow hairs per guide vs numpy writing the
    same arrays raw, both through the same temporary file and rename
    (``atomic_open``): replacing a file costs ext4 here about as much as
    writing it (it frees the old file's blocks), and the peer pays it too;
(c) our .hair export of a Curves object vs Blender's Alembic export of it
    (which leaves the colour out: the sizes are printed);
(d) .tfx export of the bear with 19 follow hairs a guide (961k strands, the thesis's;
    4 vertices a strand already: packed as it is) vs our
    .hair export of it (issue 26: within 2x), and (e) the same resampled to 8
    vertices on the Catmull-Rom spline (what resampling costs; no aim).

Ours and the peer run alternately, best of N each, so that drift on a shared
machine hits both alike. Before each timed write both outputs are flushed to
disk (untimed), so every timed call replaces a file already written out, as
an export over an earlier export does: replacing a file still in the page
cache is cheaper and varies with how far writeback got, which made (b) and
(c) swing 2x between runs.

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
from hair_preview.addon.formats import hair_format, tressfx
from hair_preview.addon.formats.tfx_export import TfxOptions, export_tfx
from hair_preview.addon.files.atomic_write import atomic_open

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data", "tressfx")


def on_disk(*paths):
    """Flush these files, where they exist, to disk."""
    for path in paths:
        if os.path.exists(path):
            fd = os.open(path, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)


def best_of_pair(ours, peer, repeat=9, settle=None):
    """The best time of each, the two called alternately, ``settle()`` untimed before each
    call; each is called once untimed first, so that every timed write replaces a file."""
    ours(), peer()
    times = ([], [])
    for _ in range(repeat):
        for fn, spent in zip((ours, peer), times):
            if settle:
                settle()
            t = time.perf_counter()
            fn()
            spent.append(time.perf_counter() - t)
    return min(times[0]), min(times[1])


def report(label, ours, peer, peer_name, aim):
    ratio = ours / peer
    print(f"{label}: ours {ours * 1e3:.1f} ms, {peer_name} {peer * 1e3:.1f} ms, ratio {ratio:.2f}x (aim {aim})")
    return ratio


def bench_curves_read(tmp):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    groom = scalp_groom(100_000, 16, "wavy", seed=1)
    obj = hair_io.add_curves_object(groom, "Hair")
    depsgraph = bpy.context.evaluated_depsgraph_get()
    same = [groom.points, groom.thickness, groom.color, groom.offsets]
    ours, peer = best_of_pair(lambda: hair_io.object_to_strands(obj, depsgraph),
                              lambda: [np.copy(a) for a in same])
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
    arrays = [a for a in (bear.points, bear.thickness, bear.transparency, bear.color) if a is not None]

    def numpy_raw():
        with atomic_open(raw) as handle:
            for a in arrays:
                a.tofile(handle)

    ours, peer = best_of_pair(lambda: hair_format.write(out, bear), numpy_raw, settle=lambda: on_disk(out, raw))
    report(f"(b) bear .hair export, {bear.strand_count} strands / {bear.point_count} points",
           ours, peer, "numpy raw write", "<= 1.5x")
    bear = tressfx.merged(path, follow=19)   # the thesis's 961k strands
    tfx = os.path.join(tmp, "bear.tfx")
    ours, peer = best_of_pair(lambda: export_tfx(tfx, bear), lambda: hair_format.write(out, bear),
                              settle=lambda: on_disk(out, tfx))
    report(f"(d) bear .tfx export, {bear.strand_count} strands ({os.path.getsize(tfx) / 1e6:.0f} MB; .hair "
           f"{os.path.getsize(out) / 1e6:.0f} MB)", ours, peer, "our .hair export", "<= 2x")
    smooth = os.path.join(tmp, "bear8.tfx")
    ours, peer = best_of_pair(lambda: export_tfx(smooth, bear, TfxOptions(vertices=8, smooth=True)),
                              lambda: hair_format.write(out, bear), 3, settle=lambda: on_disk(out, smooth))
    report("(e) bear .tfx export resampled 4 -> 8 vertices, smooth", ours, peer, "our .hair export", "(no aim)")


def bench_against_alembic(tmp, obj):
    for o in bpy.context.view_layer.objects:
        o.select_set(o == obj)
    bpy.context.view_layer.objects.active = obj
    ours_path, abc_path = os.path.join(tmp, "ours.hair"), os.path.join(tmp, "peer.abc")
    ours, peer = best_of_pair(lambda: hair_export.export_hair(ours_path, [obj]),
                              lambda: bpy.ops.wm.alembic_export(filepath=abc_path, selected=True, start=1, end=1), 5,
                              settle=lambda: on_disk(ours_path, abc_path))
    sizes = [os.path.getsize(p) for p in (ours_path, abc_path)]
    if sizes[1] < 12 * len(obj.data.points):
        raise RuntimeError("the Alembic peer wrote less than the positions: it exported no hair")
    report(f"(c) Curves object export, 100k x 16 ({sizes[0] / 1e6:.1f} MB; Alembic {sizes[1] / 1e6:.1f} MB)",
           ours, peer, "Blender Alembic export", "< 1x")


def main():
    with tempfile.TemporaryDirectory() as tmp:
        obj = bench_curves_read(tmp)
        bench_against_alembic(tmp, obj)
        bench_bear_export(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
