"""GPU copies of the frame's meshes: one vertex buffer per mesh (position, normal, colour per
triangle corner), kept by the renderer under the mesh's key while its version holds, so an
unchanged head costs no upload from frame to frame."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from ..gpu.gl_context import GpuContext
from .meshes import MeshError, SceneMesh

CORNER_ATTRIBUTES = ("in_position", "in_normal", "in_color")   # 3 floats each, in this order
CORNER_BYTES = 36


class MeshBuffers:
    """One mesh's vertex buffer; ``vertex_array(program)`` makes (and keeps) the VAO a program
    draws it with, reading the attributes that program has (a variant may have dropped some)."""

    def __init__(self, gpu: GpuContext, mesh: SceneMesh):
        self.gpu = gpu
        self.corners = len(mesh.positions)
        self.buffer = gpu.ctx.buffer(mesh.interleaved().tobytes())
        self.uploaded_bytes = self.corners * CORNER_BYTES
        self._arrays: dict = {}

    def vertex_array(self, program):
        key = id(program)
        vao = self._arrays.get(key)
        if vao is None:
            used = [name for name in CORNER_ATTRIBUTES if name in program]
            layout = " ".join("3f" if name in used else "12x" for name in CORNER_ATTRIBUTES)
            vao = self._arrays[key] = self.gpu.ctx.vertex_array(program, [(self.buffer, layout, *used)])
        return vao

    def release(self) -> None:
        for vao in self._arrays.values():
            vao.release()
        self._arrays.clear()
        self.buffer.release()


@dataclass
class FrameMesh:
    """One mesh as this frame draws it."""

    name: str
    mesh: SceneMesh
    buffers: MeshBuffers
    gpu_state: str


class MeshPool:
    """The renderer's meshes by key: a mesh with the version it had last frame is reused, any
    other is uploaded again; a key no longer given is released."""

    def __init__(self, gpu: GpuContext):
        self.gpu = gpu
        self._held: dict = {}        # key -> (version, MeshBuffers)

    def frame_meshes(self, meshes) -> tuple:
        """(FrameMeshes of the meshes with triangles, bytes uploaded)."""
        out, uploaded, keys = [], 0, set()
        for i, mesh in enumerate(meshes):
            if not isinstance(mesh, SceneMesh):
                raise MeshError(f"mesh {i}: expected a SceneMesh, got {type(mesh).__name__}")
            if mesh.key in keys:
                raise MeshError(f"two meshes share the key {mesh.key!r}")
            keys.add(mesh.key)
            if not mesh.triangle_count:
                continue
            buffers, state = self._buffers(mesh)
            uploaded += buffers.uploaded_bytes if state != "reused" else 0
            out.append(FrameMesh(mesh.key, mesh, buffers, state))
        for key in set(self._held) - keys:
            self._held.pop(key)[1].release()
        return out, uploaded

    def _buffers(self, mesh: SceneMesh) -> tuple:
        held: Optional[tuple] = self._held.get(mesh.key)
        if held is not None and mesh.version is not None and held[0] == mesh.version:
            return held[1], "reused"
        if held is not None:
            held[1].release()
        buffers = MeshBuffers(self.gpu, mesh)
        self._held[mesh.key] = (mesh.version, buffers)
        return buffers, "built" if held is None else "rebuilt"

    def release(self) -> None:
        for _, buffers in self._held.values():
            buffers.release()
        self._held.clear()
