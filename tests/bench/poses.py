"""Animated input for the benchmarks: a volume frame of moving hair rebuilds its grid, a still
groom reuses it, so a benchmark of rebuilds alternates two poses."""
import numpy as np


def animated(strands):
    """Two poses a hair's width apart: alternating them makes every frame a new pose."""
    moved = strands.transformed(np.eye(4))
    moved.points = moved.points + np.float32(1e-5)
    return [strands, moved]
