"""The add-on's Python: model, renderer, simulation, metrics; bpy only in blender/."""
