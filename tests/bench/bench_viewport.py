"""The overlay's redraw in a real window against Blender's own, in one run per window:
tests/window/viewport_bench.py times ``bpy.ops.wm.redraw_timer(type='DRAW_WIN')`` on the same
legacy particle hair (20k strands × 17 points and 137k by default), window and view, in
Blender's Solid and Material Preview and in the overlay's navigation and full modes, near (the
hair fills the view) and far (small: the volume LoD where auto picks it). Blender draws the
particle hair under the overlay too, so each overlay mode has two figures: the window's redraw
and the overlay's own draw (its report's draw_ms). "+meshes": what Meshes in the Viewport adds
to the full mode's redraw (the window / the overlay's own draw), the emitter shadowed and shadowing.

Aims (issue 11): navigation redraw ≤ Blender's Solid at 20k and ≤ 0.5× Solid at 137k (volume
LoD where auto picks it); the full mode's time reported. Software GL (llvmpipe) on a shared
CPU: compare the ratios of one run, not the milliseconds.

Run by hand (not part of ``make test``; ``make blender-3.4`` / ``make blender-chroot`` set the
windows up): ``.venv/bin/python tests/bench/bench_viewport.py [--windows 3.4,4.3-opengl]
[--counts 20000,137000] [--redraws 3] [--size 1280x720] [--offscreen] [--repo DIR]`` (--offscreen: the
offscreen path in OpenGL windows too; DIR: the checkout whose extension zip the 4.3 and 5.2 windows run)
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # tests/: window.launch
from window import launch  # noqa: E402

AIMS = {20000: 1.0, 137000: 0.5}   # navigation / Solid, at most


def table(window: str, result: dict) -> str:
    lines = [f"{window}: Blender {result['blender']}, {result['gpu']}, {result['window'][0]}x"
             f"{result['window'][1]}, {result['redraws']} redraws each, ms per DRAW_WIN redraw "
             "(navigation and full: the window / the overlay's own draw)",
             f"{'strands':>8} {'view':>4} {'px':>5} {'Solid':>7} {'Material':>8} {'navigation':>13} "
             f"{'full':>15} {'nav/Solid':>10} {'full/Solid':>11} {'+meshes':>13}  LoD (mode) nav / full, aim"]
    for row in result["rows"]:
        solid = row["solid_ms"]
        aim = AIMS.get(row["strands"])
        verdict = "" if aim is None else \
            f"nav/Solid <= {aim}: {'met' if row['navigation_ms'] / solid <= aim else 'missed'}"
        lod = f"{'+'.join(row['navigation_lod'])} ({row['navigation_mode']}) / {'+'.join(row['full_lod'])} " \
              f"({row['full_mode']})"
        nav = f"{row['navigation_ms']:.0f}/{row['navigation_draw_ms']:.0f}"
        full = f"{row['full_ms']:.0f}/{row['full_draw_ms']:.0f}"
        ratios = (f"{row['navigation_ms'] / solid:.2f}/{row['navigation_draw_ms'] / solid:.2f}",
                  f"{row['full_ms'] / solid:.2f}/{row['full_draw_ms'] / solid:.2f}")
        meshes = f"{row['meshes_ms'] / row['full_ms'] - 1:+.0%}/{row['meshes_draw_ms'] / row['full_draw_ms'] - 1:+.0%}"
        lines.append(f"{row['strands']:>8} {row['view']:>4} {max(row['projected_px']):>5.0f} {solid:>7.0f} "
                     f"{row['material_ms']:>8.0f} {nav:>13} {full:>15} {ratios[0]:>10} {ratios[1]:>11} {meshes:>13}  "
                     f"{lod}, {verdict}; unchanged redraw (composited again) {row['full_again_ms']:.0f} ms")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", default="20000,137000")
    parser.add_argument("--redraws", type=int, default=3)
    launch.bench_flags(parser, "3.4,4.3-opengl", "1280x720", 3600)
    args = parser.parse_args()
    status = 0
    for window, result, failed in launch.bench_windows(args, "bench", "viewport_bench.py",
                                                       ["--counts", args.counts, "--redraws", args.redraws]):
        status = max(status, int(failed))
        if result is not None and result.get("rows"):
            print(table(window, result))
    return status


if __name__ == "__main__":
    sys.exit(main())
