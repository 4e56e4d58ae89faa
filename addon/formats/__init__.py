"""Hair file formats (no bpy), one module each, behind one registry (registry.py: the kinds,
the rule for what a file is); loading.py turns any of them into one StrandSet."""
