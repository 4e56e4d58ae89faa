"""File formats (no bpy): Cem Yuksel .hair read/write, TressFX .tfx read."""
