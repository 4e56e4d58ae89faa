"""Blender's own ``.blend`` files: known here by their first bytes (plain, gzip or zstd
compressed), opened only by Blender (addon/blender/hair_export.open_blend), never read here."""
from __future__ import annotations

from .base import Format

MAGIC = b"BLEN"
COMPRESSED = (b"\x1f\x8b", b"\x28\xb5")   # gzip (Blender 2.8-2.9x), zstd (3.0+)


def is_blend(head: bytes) -> bool:
    return head.startswith(MAGIC) or head[:2] in COMPRESSED


FORMAT = Format("blend", "Blender scene", (".blend",), detect=is_blend, opened_by_blender=True)
