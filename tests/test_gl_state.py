"""gl_state: a frame leaves the GL state as it found it, read back through raw glGet*."""
import moderngl
import numpy as np
import pytest

from hair_preview.addon.gpu import gl_state

VS = """#version 330
void main() { gl_Position = vec4(vec2(gl_VertexID % 2, gl_VertexID / 2) * 4.0 - 1.0, 0.0, 1.0); }
"""
FS = """#version 330
out vec4 color;
void main() { color = vec4(1.0, 0.0, 1.0, 1.0); }
"""

# Two distinct states ("looks") put on a context through moderngl; look 0 is the unusual one.
LOOKS = (
    dict(flags=moderngl.BLEND | moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.PROGRAM_POINT_SIZE,
         viewport=(3, 5, 17, 19), blend_func=(moderngl.ONE, moderngl.DST_COLOR, moderngl.ZERO, moderngl.SRC_ALPHA),
         blend_equation=(moderngl.FUNC_REVERSE_SUBTRACT, moderngl.MAX), depth_func=">", cull_face="front",
         front_face="cw", point_size=3.0, color_mask=(True, False, True, False), depth_mask=False),
    dict(flags=moderngl.NOTHING, viewport=(0, 0, 16, 16),
         blend_func=(moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ONE, moderngl.ONE),
         blend_equation=(moderngl.FUNC_ADD, moderngl.FUNC_ADD), depth_func="<", cull_face="back",
         front_face="ccw", point_size=1.0, color_mask=(True, True, True, True), depth_mask=True),
)
GL_GREATER, GL_FRONT, GL_CW, GL_TEXTURE0 = 0x0204, 0x0404, 0x0900, 0x84C0
# what moderngl changes between the looks: all of it must show in differences()
CHANGED = {"program", "vertex_array", "draw_framebuffer", "read_framebuffer", "viewport", "blend_func",
           "blend_equation", "depth_func", "depth_mask", "cull_face_mode", "front_face", "point_size", "blend",
           "depth_test", "cull_face", "program_point_size", "shader_storage[2]", "shader_storage[7]",
           "shader_storage_buffer", "color_mask[0]", "texture[4]", "image_unit[1]", "active_texture"}


class Scene:
    """Two of each GL object on one moderngl context, and :meth:`apply` to put on a look."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self.programs = [ctx.program(vertex_shader=VS, fragment_shader=FS) for _ in LOOKS]
        self.vaos = [ctx.vertex_array(program, []) for program in self.programs]
        self.targets = [(ctx.texture((16, 16), 4), ctx.depth_texture((16, 16))) for _ in LOOKS]
        self.fbos = [ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
                     for color, depth in self.targets]
        self.buffers = [ctx.buffer(reserve=1024) for _ in range(4)]
        self.textures = [ctx.texture((4, 4), 4) for _ in LOOKS]
        self.images = [ctx.texture((4, 4), 1, dtype="f4") for _ in LOOKS]

    def apply(self, i: int) -> None:
        ctx, look, fbo = self.ctx, LOOKS[i], self.fbos[i]
        fbo.color_mask, fbo.depth_mask = look["color_mask"], look["depth_mask"]
        whole, ranged = self.buffers[2 * i:2 * i + 2]
        # a scope left open: uses fbo, sets the flags, binds `whole` with glBindBufferBase as a host would
        ctx.scope(fbo, enable_only=look["flags"], storage_buffers=[(whole, 2 + 5 * i)]).__enter__()
        ctx.viewport = look["viewport"]
        ctx.blend_func, ctx.blend_equation = look["blend_func"], look["blend_equation"]
        ctx.depth_func, ctx.cull_face, ctx.front_face = look["depth_func"], look["cull_face"], look["front_face"]
        ctx.point_size = look["point_size"]
        self.vaos[i].render(vertices=3)  # leaves its program and VAO bound
        ranged.bind_to_storage_buffer(7 - 5 * i, offset=256, size=128)
        self.textures[i].use(4)
        self.images[i].bind_to_image(1, read=i == 0, write=True)
        if i:
            self.textures[i].use(9)  # another active unit

    def release(self):
        # moderngl rebinds its last used framebuffer by name after making one: point it at 0
        self.ctx.detect_framebuffer(0).use()
        for group in (self.vaos, self.programs, self.fbos, *self.targets, self.buffers, self.textures, self.images):
            for obj in group:
                obj.release()


def assert_look_0(snapshot: dict, scene: Scene):
    """The raw state is look 0's, object by object."""
    assert snapshot["program"] == scene.programs[0].glo
    assert snapshot["vertex_array"] == scene.vaos[0].glo
    assert snapshot["draw_framebuffer"] == snapshot["read_framebuffer"] == scene.fbos[0].glo
    assert snapshot["viewport"] == (3, 5, 17, 19)
    assert snapshot["blend"] and snapshot["depth_test"] and snapshot["cull_face"]
    assert snapshot["blend_func"] == LOOKS[0]["blend_func"]
    assert snapshot["blend_equation"] == LOOKS[0]["blend_equation"]
    assert (snapshot["depth_func"], snapshot["cull_face_mode"], snapshot["front_face"]) == (GL_GREATER, GL_FRONT, GL_CW)
    assert snapshot["depth_mask"] == 0 and snapshot["color_mask[0]"] == (1, 0, 1, 0)
    assert snapshot["shader_storage[2]"] == (scene.buffers[0].glo, 0, 0)  # glBindBufferBase
    assert snapshot["shader_storage[7]"] == (scene.buffers[1].glo, 256, 128)
    assert snapshot["texture[4]"] == (scene.textures[0].glo, 0)
    assert snapshot["active_texture"] == GL_TEXTURE0 + 4
    assert snapshot["image_unit[1]"][0] == scene.images[0].glo


@pytest.fixture
def scene(gpu):
    gpu.make_current()
    made = Scene(gpu.ctx)
    yield made
    made.release()


def test_restore_puts_back_every_field(gpu, scene):
    scene.apply(0)
    first = gl_state.capture()
    assert_look_0(first, scene)
    scene.apply(1)
    second = gl_state.capture()
    changed = {line.split(":")[0] for line in gl_state.differences(first, second)}
    assert CHANGED <= changed, CHANGED - changed
    gl_state.restore(first)
    assert gl_state.differences(first, gl_state.capture()) == []
    gl_state.restore(second)
    assert gl_state.differences(second, gl_state.capture()) == []
    assert gpu.ctx.error == "GL_NO_ERROR"


def test_preserved_restores_after_an_exception(gpu, scene):
    scene.apply(0)
    before = gl_state.capture()

    class Boom(Exception):
        pass

    with pytest.raises(Boom):
        with gl_state.preserved() as snapshot:
            assert snapshot == before
            scene.apply(1)
            assert gl_state.differences(before, gl_state.capture())
            raise Boom
    assert gl_state.differences(before, gl_state.capture()) == []
    assert gpu.ctx.error == "GL_NO_ERROR"


def test_attached_context_frame_leaves_the_host_state(gpu, attached, scene):
    assert attached is not gpu.ctx
    scene.apply(0)  # the host's state, set through the host's moderngl context
    before = gl_state.capture()
    assert_look_0(before, scene)
    with gl_state.preserved():
        # one GL context under both; detecting it moves moderngl's scratch texture unit (the last)
        assert attached.detect_framebuffer().glo == scene.fbos[0].glo
        target = attached.texture((8, 8), 4)
        fbo = attached.framebuffer(color_attachments=[target])
        program = attached.program(vertex_shader=VS, fragment_shader=FS)
        vao = attached.vertex_array(program, [])
        fbo.use()
        attached.enable_only(moderngl.NOTHING)
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        vao.render(vertices=3)
        pixels = np.frombuffer(fbo.read(components=4), np.uint8).reshape(8, 8, 4)
        during = gl_state.capture()
        for obj in (vao, program, fbo, target):
            obj.release()
    assert (pixels == (255, 0, 255, 255)).all()
    scratch = f"texture[{gpu.ctx.info['GL_MAX_TEXTURE_IMAGE_UNITS'] - 1}]"  # moderngl's scratch unit
    changed = {line.split(":")[0] for line in gl_state.differences(before, during)}
    assert {"program", "vertex_array", "draw_framebuffer", "read_framebuffer", "viewport", "blend", "depth_test",
            "cull_face", "program_point_size", "color_mask[0]", "active_texture", scratch} <= changed
    assert gl_state.differences(before, gl_state.capture()) == []
    assert gpu.ctx.error == "GL_NO_ERROR"


def test_rows_of_a_newer_gl_are_skipped(gpu, scene, monkeypatch):
    monkeypatch.setattr(gl_state._GL, "version", lambda self: 33)
    scene.apply(0)
    old = gl_state.capture()
    assert not [key for key in old if key.startswith(("shader_storage", "image_unit", "atomic", "draw_indirect",
                                                        "dispatch_indirect"))]
    assert old["viewport"] == (3, 5, 17, 19) and "uniform_block[0]" in old
    scene.apply(1)
    gl_state.restore(old)
    assert gl_state.differences(old, gl_state.capture()) == []
    assert gpu.ctx.error == "GL_NO_ERROR"


def test_capture_without_a_current_context_says_so(gpu):
    gpu.ctx.__exit__(None, None, None)  # glcontext's EGL exit: no context current
    try:
        with pytest.raises(RuntimeError, match="no OpenGL context is current"):
            gl_state.capture()
    finally:
        gpu.make_current()
