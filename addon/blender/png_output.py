"""PNG through Blender's image API with the sRGB view transform (no
hand-written encoder), written to a temporary name and renamed like every
other output (a render's files are renamed together: see render_job)."""
from __future__ import annotations

import bpy
import numpy as np

from ..files.atomic_write import replaced_on_success
from ..strands import HairError


def write_png(path: str, rgba_premultiplied: np.ndarray, scene=None) -> None:
    """``rgba_premultiplied``: (H, W, 4) linear float, row 0 at the top."""
    height, width = rgba_premultiplied.shape[:2]
    image = bpy.data.images.new("hair_preview_png", width, height, alpha=True, float_buffer=True)
    try:
        image.alpha_mode = "PREMUL"
        pixels = np.ascontiguousarray(np.clip(rgba_premultiplied[::-1], 0.0, None), dtype=np.float32)
        image.pixels.foreach_set(pixels.ravel())
        scene = scene or bpy.context.scene
        view = scene.view_settings
        saved = (view.view_transform, view.look, view.exposure, view.gamma,
                 scene.display_settings.display_device, scene.render.image_settings.file_format,
                 scene.render.image_settings.color_mode)
        try:
            scene.display_settings.display_device = "sRGB"
            view.view_transform, view.look, view.exposure, view.gamma = "Standard", "None", 0.0, 1.0
            scene.render.image_settings.file_format = "PNG"
            scene.render.image_settings.color_mode = "RGBA"
            with replaced_on_success(path, ".png") as tmp:
                try:
                    image.save_render(tmp, scene=scene)
                except RuntimeError as exc:
                    raise HairError(f"cannot write the PNG ({str(exc).strip()})", path) from None
        finally:
            (view.view_transform, view.look, view.exposure, view.gamma,
             scene.display_settings.display_device, scene.render.image_settings.file_format,
             scene.render.image_settings.color_mode) = saved
    finally:
        bpy.data.images.remove(image)
