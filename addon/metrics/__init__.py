"""Image metrics for comparing renders (numpy; FLIP through the optional flip-evaluator)."""
from .image_error import ImageError, composite, downsample, flip_map, image_error, srgb_composite
from .tone import block_tone_error, srgb_encode

__all__ = ["ImageError", "block_tone_error", "composite", "downsample", "flip_map", "image_error", "srgb_composite",
           "srgb_encode"]
