"""Compute dispatch sizes: how many work groups cover a count of invocations.

A 1-D dispatch longer than MAX_GROUPS_X groups goes on along y; the kernels number their
groups ``gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x`` (volume_common.glsl's
linear_invocation, sim_common.glsl's sim_group_index) and return past the count."""
from __future__ import annotations

MAX_GROUPS_X = 65535    # the GL minimum of GL_MAX_COMPUTE_WORK_GROUP_COUNT[0]: more go along y


def dispatch_groups(invocations: int, local_size: int = 1) -> tuple:
    """(x, y, 1) work groups of ``local_size`` invocations covering ``invocations`` (at least
    one group), x at most MAX_GROUPS_X."""
    groups = max(1, -(-int(invocations) // int(local_size)))
    gx = min(groups, MAX_GROUPS_X)
    return gx, -(-groups // gx), 1


def grid_groups(shape, local_size: int) -> tuple:
    """Work groups of ``local_size`` along each axis covering a 2-D or 3-D ``shape`` (1 on a
    missing z), for kernels with a square or cubic local size."""
    sizes = tuple(max(1, -(-int(n) // int(local_size))) for n in shape)
    return sizes + (1,) * (3 - len(sizes))
