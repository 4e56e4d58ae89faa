"""register()/unregister() for the whole add-on, in dependency order."""
import bpy

from . import compat, live_updates, native_display, operators, panel, properties, sim_operators, viewport

_modules = (properties, operators, sim_operators, panel, live_updates, viewport)
_cli_handle = None


def _cli(argv):
    from ..cli import main
    return main(list(argv))


def register():
    global _cli_handle
    for module in _modules:
        module.register()
    native_display.register()
    if compat.has_cli_commands():
        _cli_handle = bpy.utils.register_cli_command("hair_preview", _cli)


def unregister():
    """Blender's own strand drawing comes back first, whatever fails after."""
    global _cli_handle
    native_display.unregister()
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    for module in reversed(_modules):
        module.unregister()
