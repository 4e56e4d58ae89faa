// Empty every layer of the ShortCut depth image before the depth pass: on the GPU, so a frame
// uploads nothing.
#define HP_SHORTCUT_BUILD
#include "shortcut/shortcut.glsl"

layout(local_size_x = HP_GROUP_SHORTCUT_CLEAR, local_size_y = HP_GROUP_SHORTCUT_CLEAR) in;

uniform ivec2 hp_layer_size;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, hp_layer_size))) return;
    for (int k = 0; k < HP_SHORTCUT_LAYERS; ++k) {
        imageStore(hp_shortcut_depths, ivec3(p, k), uvec4(HP_SHORTCUT_EMPTY));
    }
    imageStore(hp_shortcut_depths, ivec3(p, HP_SHORTCUT_COUNT), uvec4(0u));
    imageStore(hp_shortcut_depths, ivec3(p, HP_SHORTCUT_FARTHEST), uvec4(0u));
}
