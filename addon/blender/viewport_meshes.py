"""The scene's meshes for the viewport overlay (Scene > Hair Preview > Meshes in the Viewport):
read again only when a mesh changed (an edit, a transform, a new frame, undo, a load), under a
version the renderer keeps their GPU copies and mesh shadow maps by. Blender draws the meshes
itself; the overlay gives them to the renderer so that they shadow the hair and take its
shadow. Only meshes near the hair are read (their bounds within REACH hair sizes of its
centre): a far environment neither casts onto nor takes the hair's shadow in the light cameras
fit to the hair."""
from __future__ import annotations

import numpy as np

from .mesh_io import scene_meshes

REACH = 2.0     # hair bounding-box sizes around the hair's centre that a mesh must reach into


class ViewportMeshes:
    """The meshes last read, their version, and the box they were culled by."""

    def __init__(self):
        self.version = 0
        self._read_for = None       # (version, box) of the meshes held
        self._meshes: list = []

    def changed(self) -> None:
        self.version += 1

    def meshes(self, scene, view_layer, space, depsgraph, hair_box) -> list:
        lo, hi = (np.asarray(v, np.float64) for v in hair_box)
        centre, half = (lo + hi) / 2.0, REACH * (hi - lo).max() / 2.0 + 1e-6
        near = (centre - half, centre + half)
        key = (self.version, tuple(np.round(near[0], 6)), tuple(np.round(near[1], 6)))
        if key != self._read_for:
            def shown(original):
                return original.visible_get(view_layer=view_layer, viewport=space) if space is not None \
                    else original.visible_get(view_layer=view_layer)
            self._meshes = scene_meshes(scene, depsgraph, key[0], shown, near)
            self._read_for = key
        return self._meshes

    def clear(self) -> None:
        self._meshes = []
        self._read_for = None
        self.changed()


MESHES = ViewportMeshes()


def frame_meshes(inputs, records) -> list:
    """The meshes one overlay frame gives the renderer: none unless the scene asks for them
    (``viewport_meshes``) and some hair has bounds."""
    preview = getattr(inputs.scene, "hair_preview", None)
    boxes = [r.bbox for r in records if r.bbox is not None]
    if preview is None or not preview.viewport_meshes or not boxes:
        return []
    box = (np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0))
    return MESHES.meshes(inputs.scene, inputs.view_layer, inputs.space, inputs.depsgraph, box)
