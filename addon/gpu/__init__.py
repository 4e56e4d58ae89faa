"""GPU plumbing shared by rendering (addon/render/) and simulation (addon/sim/), no bpy: the GL
context and its tier, GL state capture, the program cache, GPU timers, shader source loading,
the Python <-> GLSL interface machinery, uniforms and compute dispatch sizes. It imports
neither addon.render nor addon.sim; both import it."""
