"""Image metrics for comparing renders (numpy only)."""
from .tone import block_tone_error, srgb_encode

__all__ = ["block_tone_error", "srgb_encode"]
