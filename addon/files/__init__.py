"""File safety (no bpy): what a reader may open and believe (safe_input), and how every
output is written — through a temporary renamed over the target, all or none
(atomic_write)."""
