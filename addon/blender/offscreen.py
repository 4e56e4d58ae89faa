"""The offscreen path, for a Blender that draws with Vulkan or Metal (or whose OpenGL context
we could not attach to): the hair is rendered in a standalone EGL context with a Renderer of
its own, both living on a thread of their own -- glcontext makes its EGL context current when
it is created and never restores the previous one, so it is never created or used on Blender's
main thread. The frame's colour and camera depth come back as numpy, go up as gpu textures
(float data) and a gpu shader draws them "over" the viewport, depth-tested against the scene
depth and encoded for its display space. A frame whose inputs did not change is composited
again from the textures it left, without rendering."""
from __future__ import annotations

import queue
import threading
from concurrent.futures import Future
from dataclasses import replace

import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

from ..gpu import gl_context, shader_source
from ..render.passes.lod_composite import depth_projection
from ..render.passes.mesh_surfaces import HOST_DEPTH_PULL
from ..gpu.gpu_wait import finish_released
from ..render.renderer import MESH_AOVS, Renderer
from ..render.slicing import Slices

RENDER_TIMEOUT_S = 120.0     # a frame longer than this (software GL at full quality) is a failure
START_TIMEOUT_S = 30.0
READ = ("color", "depth")
SLICE_BUDGET_S = 0.04      # per draw call of a background frame: the GIL passes between them


class RenderThread:
    """A standalone EGL context and its Renderer, made, used and released on one thread.
    ``call(fn)`` runs ``fn(renderer)`` there and returns its result (or raises its error);
    ``submit(fn)`` queues it without waiting."""

    def __init__(self):
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        ready: Future = Future()
        self._thread = threading.Thread(target=self._run, args=(ready,), name="Hair Preview offscreen",
                                        daemon=True)
        self._thread.start()
        self.info = ready.result(START_TIMEOUT_S)

    def _run(self, ready: Future) -> None:
        try:
            context = gl_context.create_headless_context()
        except BaseException as exc:  # noqa: BLE001 - handed to the thread that waits for it
            ready.set_exception(exc)
            return
        try:
            renderer = Renderer(context)
        except BaseException as exc:  # noqa: BLE001
            context.release()
            ready.set_exception(exc)
            return
        code = context.ctx.version_code
        ready.set_result({"gl": f"{code // 100}.{code // 10 % 10}", "renderer": context.renderer,
                          "tier": context.tier.name})
        try:
            while True:
                job = self._jobs.get()
                if job is None:
                    break
                fn, future = job
                try:
                    future.set_result(fn(renderer))
                except BaseException as exc:  # noqa: BLE001 - raised again in the caller
                    future.set_exception(exc)
        finally:
            renderer.release()
            context.release()

    def submit(self, fn) -> Future:
        future: Future = Future()
        self._jobs.put((fn, future))
        return future

    def call(self, fn, timeout: float = RENDER_TIMEOUT_S):
        return self.submit(fn).result(timeout)

    def release(self, timeout: float = 10.0) -> None:
        """Release the renderer and the context on their thread, and end it."""
        if self._thread.is_alive():
            self._jobs.put(None)
            self._thread.join(timeout)


def _shader():
    info = gpu.types.GPUShaderCreateInfo()
    info.vertex_in(0, "VEC2", "pos")
    info.sampler(0, "FLOAT_2D", "hp_color")
    info.sampler(1, "FLOAT_2D", "hp_depth")
    info.push_constant("VEC4", "hp_depth_projection")
    info.push_constant("VEC4", "hp_display")
    info.push_constant("FLOAT", "hp_depth_bias")
    info.push_constant("IVEC2", "hp_offset")
    info.push_constant("IVEC2", "hp_rect_origin")
    info.push_constant("VEC4", "hp_passepartout")
    info.push_constant("FLOAT", "hp_passepartout_alpha")
    info.push_constant("BOOL", "srgbTarget")   # set by Blender: its framebuffer encodes sRGB
    info.fragment_out(0, "VEC4", "fragColor")
    info.vertex_source(shader_source.expand("viewport/offscreen_over.vert"))
    info.fragment_source(shader_source.expand("viewport/offscreen_over.frag"))
    return gpu.shader.create_from_info(info)


def _texture(image: np.ndarray, format_: str):
    """A float (H, W[, C]) image, row 0 at the top, as a GPUTexture of that layout (a 1×1
    texture for an empty one: a frame with no hair on screen)."""
    image = np.ascontiguousarray(image, np.float32)
    if not image.size:
        image = np.zeros((1, 1) + image.shape[2:], np.float32)
    height, width = image.shape[:2]
    return gpu.types.GPUTexture((width, height), format=format_,
                                data=gpu.types.Buffer("FLOAT", image.size, image.reshape(-1)))


class Compositor:
    """The gpu shader and its triangle; ``draw`` blends one frame's textures."""

    def __init__(self):
        self.shader = _shader()
        self.batch = batch_for_shader(self.shader, "TRIS", {"pos": ((-1.0, -1.0), (3.0, -1.0), (-1.0, 3.0))})

    def draw(self, textures: tuple, depth_projection: tuple, display, offset: tuple,
             blend: str = "ALPHA_PREMULT") -> None:
        """Blend (colour, depth, origin) -- textures and where their lower left lies in the
        region -- over the bound framebuffer (``blend``: premultiplied
        "over", or MULTIPLY for the hair's shadow on Blender's meshes; depth test <=, no depth
        writes), the gpu state set back as found."""
        saved = gpu.state.blend_get(), gpu.state.depth_test_get(), gpu.state.depth_mask_get()
        gpu.state.blend_set(blend)
        gpu.state.depth_test_set("LESS_EQUAL")
        gpu.state.depth_mask_set(False)
        try:
            shader = self.shader
            shader.bind()
            shader.uniform_sampler("hp_color", textures[0])
            shader.uniform_sampler("hp_depth", textures[1])
            shader.uniform_float("hp_depth_projection", depth_projection)
            shader.uniform_float("hp_display", display.uniform[:3] + (0.0,))
            shader.uniform_float("hp_depth_bias", display.depth_bias)
            shader.uniform_int("hp_offset", tuple(int(v) for v in offset))
            shader.uniform_int("hp_rect_origin", tuple(int(v) for v in textures[2]))
            frame, alpha = display.passepartout_uniforms
            shader.uniform_float("hp_passepartout", frame)
            shader.uniform_float("hp_passepartout_alpha", alpha)
            self.batch.draw(shader)
        finally:
            gpu.state.blend_set(saved[0])
            gpu.state.depth_test_set(saved[1])
            gpu.state.depth_mask_set(saved[2])


class OffscreenPath:
    """The viewport session's offscreen renderer: ``draw(...)`` renders on the thread and
    composites over the viewport; per region it keeps the last frame's textures and reuses
    them while that region's frame ``key`` is unchanged. A ``background`` frame (the refined
    and full-quality ones) is built on the thread in slices (slicing.py) while the kept frame
    stays on screen: ``draw`` returns at once, marked ``refining``, until it is whole; any other
    frame of the region abandons it."""

    name = "offscreen"

    def __init__(self, reason: str):
        self.reason = reason
        self.thread = RenderThread()
        self.compositor = None
        self._frames: dict = {}      # region -> (key, (colour, depth) textures, shadow textures, report)
        self._pending: dict = {}     # region -> (key, Future of the frame, abandon Event)

    def describe(self) -> str:
        info = self.thread.info
        return f"offscreen ({self.reason}; EGL OpenGL {info['gl']}, {info['renderer']})"

    def draw(self, hair, view, lights, settings, display, key, viewport, region=0, meshes=(),
             background: bool = False, meanwhile=None) -> dict:
        """``meshes``: the scene's, which Blender draws: they hide and shadow the hair, and the
        hair's shadow on them comes back as a factor multiplied onto Blender's drawing.
        ``meanwhile()``: what shows while a background frame builds, where the caller has it (the
        attached path's last frame, composited again; its report is returned, marked refining)."""
        if self.compositor is None:
            self.compositor = Compositor()
        kept = self._frames.get(region)
        reused = kept is not None and kept[0] == key
        refining = False
        if not reused:
            job = (hair, view, lights, settings, meshes)
            # nothing to show meanwhile (a region's first frame): rendered now
            can_wait = background and (kept is not None or meanwhile is not None)
            frame = self._background(region, key, job) if can_wait else self._now(region, job)
            if frame is not None:
                kept = self._frames[region] = (key,) + _handed_over(frame)
            refining = frame is None
        if refining and meanwhile is not None:
            return dict(meanwhile(), composited_again=True, refining=True)
        projection = kept[4]
        if kept[2] is not None:
            shadow = replace(display, exposure=0.0, gamma=1.0, depth_bias=HOST_DEPTH_PULL, passepartout=())
            self.compositor.draw(kept[2], projection, shadow, viewport[:2], blend="MULTIPLY")
        self.compositor.draw(kept[1], projection, display, viewport[:2])
        return dict(kept[3], composited_again=reused or refining, refining=refining)

    def _now(self, region, job):
        self.abandon(region)
        return self.thread.call(lambda renderer: _rendered(renderer, *job))

    def _background(self, region, key, job):
        """The frame when its background build is whole, else None (started if it was not)."""
        pending = self._pending.get(region)
        if pending is not None and pending[0] != key:
            self.abandon(region)
            pending = None
        if pending is None:
            stop = threading.Event()
            slices = Slices(SLICE_BUDGET_S, stop.is_set)
            future = self.thread.submit(lambda renderer: _rendered(renderer, *job, slices=slices))
            pending = self._pending[region] = (key, future, stop)
        if not pending[1].done():
            return None
        del self._pending[region]
        return pending[1].result()

    def refining(self) -> bool:
        """Whether a background frame is being built."""
        return bool(self._pending)

    def refined(self) -> bool:
        """Whether a background frame is whole and waits for its region's redraw."""
        return any(p[1].done() for p in self._pending.values())

    def abandon(self, region) -> None:
        pending = self._pending.pop(region, None)
        if pending is not None:
            pending[2].set()

    def drop_kept_frames(self) -> None:
        self._frames.clear()

    def forget(self, key: str) -> None:
        self._frames.clear()
        for region in list(self._pending):
            self.abandon(region)
        self.thread.submit(lambda renderer: renderer.forget(key))

    def release(self, gl: bool = True) -> None:
        """End the thread (its context is its own: ``gl``, whether Blender's window context is
        still there, does not matter here)."""
        for region in list(self._pending):
            self.abandon(region)
        self.thread.release()
        self.compositor = None
        self._frames.clear()


def _rendered(renderer, hair, view, lights, settings, meshes, slices=None):
    """The frame as numpy (on the render thread), its colour float32 whatever GL read it as
    (read back as half floats: half the bytes); ``slices``: built in slices, waits with the
    GIL released, abandoned when they say so."""
    renderer.slices = slices
    if slices is not None:
        slices.wait = lambda: finish_released(renderer.gpu.ctx)
        slices.check()
    try:
        if not meshes:
            frame = renderer.render(hair, view, lights, settings, read=READ, hand_over=True)
        else:
            frame = renderer.render(hair, view, lights, settings.replace(meshes_in_image=False),
                                    read=READ + MESH_AOVS, meshes=meshes)
    finally:
        renderer.slices = None
    if slices is not None:
        frame.report["slices"] = slices.report()
    if frame.color is not None and frame.color.dtype != np.float32:
        frame.color = frame.color.astype(np.float32)   # widened here, not on Blender's thread (gpu.Buffer is float)
    return frame, depth_projection(view.projection)


def _handed_over(rendered) -> tuple:
    """(colour, depth) textures, the mesh shadow's (factor, depth) textures or None, the
    report, the depth projection it was rendered with (Blender's main thread: gpu textures)."""
    frame, projection = rendered
    shadow = None
    if "mesh_shadow" in frame.aovs:
        factor = frame.aovs["mesh_shadow"]
        rgba = np.empty(factor.shape + (4,), np.float32)
        rgba[..., :3] = factor[..., None]
        rgba[..., 3] = factor < 1.0            # only where the hair's shadow falls
        shadow = (_texture(rgba, "RGBA32F"), _texture(frame.aovs["mesh_depth"], "R32F"), (0, 0))
    height = frame.report["height"]
    x, top, w, h = frame.report.get("hand_over_rect", (0, 0, frame.report["width"], height))
    colour = _texture(frame.color, "RGBA32F")
    return (colour, _texture(frame.depth, "R32F"), (x, height - top - h)), shadow, frame.report, projection
