"""What differs between the Blenders the add-on runs in (3.4 legacy add-on, 4.2 LTS to 5.3, the
distributions' builds on their own Python): every Blender-version feature check, asked by
feature rather than by version number, in this one place.

Found so far: ``blender -c`` commands exist from 4.2; ``Curves.add_curves`` from 4.1 (3.4
builds hair from a mesh instead); ``gpu.platform.backend_type_get`` from 3.x's GPU module
rework (older Blenders draw with OpenGL only); ``ID.session_uid`` from 3.5 (3.4 names objects
by their full name instead). Blender 5.2 (Python 3.14) needed no change of
its own: it saves .blend files zstd-compressed, which the format registry already reads."""
from __future__ import annotations

import bpy
import gpu


def has_cli_commands() -> bool:
    """``bpy.utils.register_cli_command`` (``blender -c NAME``), Blender 4.2+."""
    return hasattr(bpy.utils, "register_cli_command")


def has_curves_add(curves) -> bool:
    """``Curves.add_curves`` (hair built from counts in one call), Blender 4.1+."""
    return hasattr(curves, "add_curves")


def builds_beside_opengl() -> bool:
    """Whether a second, standalone GL context may run beside Blender's OpenGL one (the attached
    path's refined frames): Blender 3.4's window segfaults when one is made (4.2+ is fine)."""
    return bpy.app.version >= (4, 2, 0)


def nurbs_resolution_per_span() -> bool:
    """Whether a NURBS curve's resolution counts evaluated points per knot span (4.5 on: 5.0.1
    does) or per control point (4.3.2 does; 4.4 not checked)."""
    return bpy.app.version >= (4, 5, 0)


def gpu_backend() -> str:
    """The drawing backend: 'OPENGL', 'VULKAN', 'METAL' (OpenGL where Blender cannot say)."""
    get = getattr(getattr(gpu, "platform", None), "backend_type_get", None)
    return get() if get is not None else "OPENGL"


def object_identity(obj):
    """An object's identity for the session: ``session_uid`` (kept across undo and renames)
    where Blender has it, else its full name (Blender 3.4)."""
    uid = getattr(obj, "session_uid", None)
    return uid if uid is not None else obj.name_full


def uses_nodes(material) -> bool:
    """Whether a material renders from its node tree: always from 5.0, where ``use_nodes`` is
    deprecated (read here with its warning silenced), else as ``use_nodes`` says."""
    import warnings
    if material.node_tree is None:
        return False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return bool(getattr(material, "use_nodes", True))


def node_tree_of(material):
    """The material's node tree, made when it has none (``use_nodes`` before 5.0)."""
    import warnings
    if material.node_tree is None or not uses_nodes(material):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            material.use_nodes = True
    return material.node_tree


def corner_normals(mesh, count: int):
    """The mesh's per-corner (split) normals as a flat float32 array: ``Mesh.corner_normals``
    from 4.1, before that ``calc_normals_split`` and the loops' ``normal``."""
    import numpy as np
    out = np.empty(count * 3, np.float32)
    if hasattr(mesh, "corner_normals"):
        mesh.corner_normals.foreach_get("vector", out)
    else:
        mesh.calc_normals_split()
        mesh.loops.foreach_get("normal", out)
    return out
