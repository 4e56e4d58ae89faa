"""The CLI's choices that the renderer defines, kept apart so that parsing loads no renderer."""
from __future__ import annotations


class RendererChoices:
    """Choices the renderer defines (the technique registry, the LoD names), read when first
    asked, so verbs that render nothing never load the renderer."""

    def __init__(self, names):
        self._names = names

    def __contains__(self, value) -> bool:
        return value in self._names()

    def __iter__(self):
        return iter(self._names())

    def __len__(self) -> int:
        return len(self._names())


def _technique_names() -> tuple:
    from .render import techniques
    return techniques.names()


def _lod_names() -> tuple:
    from .render.lod import LODS
    return LODS


OIT_CHOICES = RendererChoices(_technique_names)
LOD_CHOICES = RendererChoices(_lod_names)
