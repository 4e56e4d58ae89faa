// Empty every per-pixel list and the node counter before a build (hp_head_clear = the list
// end), or zero the per-pixel counts before a count pass (0): on the GPU, so a frame uploads no
// head image.
#include "linked_lists/fragment_list.glsl"

layout(local_size_x = HP_GROUP_LIST_CLEAR, local_size_y = HP_GROUP_LIST_CLEAR) in;

uniform ivec2 hp_head_size;
uniform uint hp_head_clear;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (p == ivec2(0)) hp_fragment_counter = 0u;
    if (any(greaterThanEqual(p, hp_head_size))) return;
    imageStore(hp_fragment_heads, p, uvec4(hp_head_clear));
}
