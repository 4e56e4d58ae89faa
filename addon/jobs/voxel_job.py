"""One voxelize request's checks and file: the hair's grid range, the points no voxel counted,
GRID.npz written whole or not at all."""
from __future__ import annotations

import numpy as np

from ..files.atomic_write import replaced_on_success
from ..strands import HairError, StrandSet


def check_grid_range(strands: StrandSet, res: int, path: str) -> None:
    """Refuse hair whose grid float32 cannot hold: voxels with no finite reciprocal."""
    from ..render.volume import fit_grid
    lo, hi = strands.bbox()
    origin, voxel = fit_grid(lo, hi, res)
    with np.errstate(all="ignore"):
        inverse = np.float32(1.0) / voxel
        far = origin + voxel * np.float32(res)
    if not (np.isfinite(inverse).all() and np.isfinite(far).all() and (voxel > 0).all()):
        size = float(np.linalg.norm(np.asarray(hi, np.float64) - lo))
        raise HairError(f"the hair is {size:.3g} units across: its {res}^3 voxels do not fit float32", path)


def points_lost(strands: StrandSet, grid) -> int:
    """Points whose voxel (found as the shaders find it) the grid left at zero."""
    from ..render.volume.grid import to_grid
    if not strands.point_count:
        return 0
    n = grid.density.shape[0]
    with np.errstate(all="ignore"):
        g = to_grid(strands.points, grid.origin, grid.voxel_size)
    inside = np.isfinite(g).all(axis=1) & ((g >= 0.0) & (g <= np.float32(n))).all(axis=1)
    v = np.clip(np.floor(np.where(np.isfinite(g), g, 0.0)).astype(np.int64), 0, n - 1)
    counted = grid.density[v[:, 0], v[:, 1], v[:, 2]] > 0
    return int(np.count_nonzero(~(inside & counted)))


def write_grid(out: str, grid) -> None:
    """GRID.npz: density, tangent, origin and voxel size, renamed into place once written."""
    with replaced_on_success(out, ".npz", "--out") as tmp:
        with open(tmp, "wb") as handle:
            np.savez_compressed(handle, density=grid.density.astype(np.uint32),
                                tangent=grid.tangent.astype(np.float32),
                                origin=np.asarray(grid.origin, np.float32),
                                voxel_size=np.asarray(grid.voxel_size, np.float32))
