"""Everything that imports bpy: scene reading, operators, panels, CLI verbs."""
