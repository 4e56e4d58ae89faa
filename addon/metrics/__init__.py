"""Image metrics for comparing renders (numpy; FLIP through flip-evaluator where it imports,
else the numpy LDR-FLIP in flip_ldr.py)."""
from .flip_ldr import flip_ldr
from .image_error import (ImageError, composite, downsample, flip_implementation, flip_map, image_error,
                          srgb_composite)
from .tone import block_tone_error, srgb_encode

__all__ = ["ImageError", "block_tone_error", "composite", "downsample", "flip_implementation", "flip_ldr", "flip_map",
           "image_error", "srgb_composite", "srgb_encode"]
