"""Far level of detail: strand voxelization and volume raymarching (vkhr's minified path)."""
from .grid import (DEFAULT_RESOLUTION, FILTERS, MAX_RESOLUTION, METHODS, MIN_RESOLUTION,
                   VolumeError, VoxelGrid, fit_grid)
from .voxelize import Voxelizer, voxelize

__all__ = ["DEFAULT_RESOLUTION", "FILTERS", "MAX_RESOLUTION", "METHODS", "MIN_RESOLUTION",
           "VolumeError", "VoxelGrid", "fit_grid", "Voxelizer", "voxelize"]
