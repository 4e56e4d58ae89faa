"""Strand dynamics (TressFX-style): the numpy reference (reference.py) and the GPU kernels
(gpu.py, gpu_shaders/sim/) step the same state (hair.py) with the same parameters (params.py).
No bpy: the CLI and the Blender side hand it strands and the scalp's pose."""
