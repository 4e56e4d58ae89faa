"""The techniques the add-on ships, registered in the order the CLI and the UI list them
(addon/render/__init__.py imports this first, so every Settings sees them). A new technique: its module and one line here."""
from . import lists, opaque, register, shortcut

for _module in (lists, shortcut, opaque):
    register(_module.TECHNIQUE)
