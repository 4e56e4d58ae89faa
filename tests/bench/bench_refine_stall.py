"""How long Blender's UI stops while the overlay refines, in real windows
(tests/window/refine_stall.py): the longest gap between 10 ms timer calls from the last view
move until the full-quality frame is on screen, with that frame's bytes read back and redraw
time. Aim (issue 28): no gap above 0.25 s at 20k strands on llvmpipe.

    .venv/bin/python tests/bench/bench_refine_stall.py [--windows 5.2-vulkan,...] [--count 20000]
        [--size 1600x900] [--repo DIR] [--offscreen]   (DIR: the checkout whose `make extension` zip
        is measured; --offscreen: HAIR_PREVIEW_OFFSCREEN=1, the offscreen path in OpenGL windows too)
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # tests/: window.launch
from window import launch  # noqa: E402

AIM_S = 0.25


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=20000)
    launch.bench_flags(parser, "5.2-vulkan,5.2-opengl", "1600x900", 1800)
    args = parser.parse_args()
    status = 0
    for window, result, failed in launch.bench_windows(args, "stall", "refine_stall.py", ["--count", args.count]):
        if failed:
            status = 1
            continue
        gap = result["longest_gap_s"]
        print(f"{window}: Blender {result['blender']} {result['backend']}, {result['gpu']}, {result['window']}, "
              f"{result['strands']} strands, {result['path']}: longest UI gap {gap:.2f} s "
              f"(aim <= {AIM_S}: {'met' if gap <= AIM_S else 'missed'}), while the frame builds "
              f"{result['longest_building_gap_s']:.3f} s, full quality {result['full_after_s']:.1f} s "
              f"after the last move, read back {result['read_back_bytes']:,} B, full redraw "
              f"{result['full_redraw_ms']:.0f} ms (overlay {result['full_draw_ms']:.0f} ms; Blender's own redraw "
              f"{result['native_redraw_ms']:.0f} ms); the overlay's last draw per stage (ms) "
              f"{result['stage_draw_ms']}; stages {result['qualities']}; the view's redraws at (s after the move) "
              f"{result['redraws_after_move_s']}; longest gaps (s, at s after the move, stage before, after) "
              f"{result['longest_gaps']}")
    return status


if __name__ == "__main__":
    sys.exit(main())
