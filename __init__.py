"""Hair Preview: game-style strand hair preview and .hair export for Blender.

Loads as a Blender 4.2+ extension (blender_manifest.toml) or, through
``bl_info``, as a legacy add-on in Blender 3.4+. bpy is imported only inside
register()/unregister(), so the formats, model and renderer import without it.
"""

bl_info = {
    "name": "Hair Preview",
    "author": "Hair Preview developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "File > Import/Export, View3D > Sidebar > Hair Preview",
    "description": "Real-time strand hair preview (Kajiya-Kay, deep shadows, OIT, volume LoD) and .hair export",
    "category": "Import-Export",
}


def register():
    from .addon.blender import registration
    registration.register()


def unregister():
    from .addon.blender import registration
    registration.unregister()
