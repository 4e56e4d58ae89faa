"""One hair object's voxel grid, kept across frames (the AO density and the far LoD's
volume each keep one): voxelized on the GPU by the object's own Voxelizer (tier 4.3) or
with numpy and uploaded (tier 3.3), and rebuilt only when the key it was built for (the
object's version, the grid's knobs) changes."""
from __future__ import annotations

from typing import Optional

from .cpu_voxelize import release_grid, upload_grid, voxelize_cpu
from .grid import VoxelGrid


class ObjectGrid:
    def __init__(self, gpu, tangents: bool):
        self.gpu = gpu
        self.tangents = tangents
        self.voxelizer = None
        self.grid: Optional[VoxelGrid] = None
        self.built_for = None
        self.uploaded_bytes = 0      # of the last build

    def kept(self, key) -> bool:
        """The grid built for ``key`` is still here (a None key never is: unversioned hair)."""
        return key is not None and key == self.built_for and self.grid is not None

    def build(self, strands, key, on_gpu: bool, resolution: int, method: str, filter: Optional[str],
              mip: bool, strand_stride: int = 1, bbox=None, buffers=None) -> VoxelGrid:
        """``buffers``: the object's SSBO StrandBuffers to voxelize from (no second upload)."""
        if on_gpu:
            self._release_cpu_grid()
            if self.voxelizer is None:
                from .voxelize import Voxelizer
                # No timer queries of its own: the frame graph times the pass, and
                # GL_TIME_ELAPSED queries do not nest.
                self.voxelizer = Voxelizer(self.gpu, tangents=self.tangents, timing=False, wall_clock=False)
            before = self.voxelizer.uploaded_bytes
            self.grid = self.voxelizer.run(strands, resolution, method, filter, mip=mip,
                                           strand_stride=strand_stride, bbox=bbox, points_changed=True,
                                           buffers=buffers)
            self.uploaded_bytes = self.voxelizer.uploaded_bytes - before
        else:
            self._release_cpu_grid()
            cpu = voxelize_cpu(strands, resolution, "vertex", filter, strand_stride=strand_stride,
                               tangents=self.tangents)
            self.grid = upload_grid(self.gpu, cpu, mip=mip)
            self.uploaded_bytes = 6 * resolution ** 3 * (2 if self.tangents else 1)
        self.built_for = key
        return self.grid

    def _release_cpu_grid(self):
        if self.grid is not None and self.voxelizer is None:
            release_grid(self.grid)
        self.grid = None
        self.built_for = None

    def release(self):
        self._release_cpu_grid()
        if self.voxelizer is not None:
            self.voxelizer.release()
            self.voxelizer = None
