#version 450
#extension GL_GOOGLE_include_directive : require
// Composite pass (the thesis's Listing 6): final = lit * phong + shadowed * ambient.
layout(local_size_x = 8, local_size_y = 8) in;
#include "bindings.glsl"
layout(set = 0, binding = 5, r32f) uniform readonly image2D shadow_factor;
layout(set = 0, binding = 8, rgba32f) uniform readonly image2D g_phong;
layout(set = 0, binding = 9, rgba32f) uniform readonly image2D g_ambient;
layout(set = 0, binding = 10, rgba8) uniform writeonly image2D final_image;
void main() {
    ivec2 ip = ivec2(gl_GlobalInvocationID.xy);
    if (ip.x >= int(frame.dims.x) || ip.y >= int(frame.dims.y)) return;
    float shadowed = imageLoad(shadow_factor, ip).x;
    vec3 c = (1.0 - shadowed) * imageLoad(g_phong, ip).rgb + shadowed * imageLoad(g_ambient, ip).rgb;
    imageStore(final_image, ip, vec4(clamp(c, 0.0, 1.0), 1.0));
}
