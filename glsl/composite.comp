#version 450
#extension GL_GOOGLE_include_directive : require
// Composite pass (the thesis's Listing 6): final = lit * phong + shadowed * ambient.
// HVK_DENOISED (the variant of a frame with a denoiser): the factor is the denoise pass's.
#include "frame.glsl"
layout(local_size_x = HVK_LOCAL_SIZE, local_size_y = HVK_LOCAL_SIZE) in;
#ifdef HVK_DENOISED
layout(set = 0, binding = HVK_BINDING_DENOISED, r32f) uniform readonly image2D shadow_factor;
#else
layout(set = 0, binding = HVK_BINDING_SHADOW, r32f) uniform readonly image2D shadow_factor;
#endif
layout(set = 0, binding = HVK_BINDING_PHONG, rgba32f) uniform readonly image2D g_phong;
layout(set = 0, binding = HVK_BINDING_AMBIENT, rgba32f) uniform readonly image2D g_ambient;
layout(set = 0, binding = HVK_BINDING_FINAL, rgba8) uniform writeonly image2D final_image;
void main() {
    ivec2 ip = ivec2(gl_GlobalInvocationID.xy);
    if (ip.x >= int(frame.dims.x) || ip.y >= int(frame.dims.y)) return;
    float shadowed = imageLoad(shadow_factor, ip).x;
    // A pixel wholly lit or wholly shadowed reads one of the two colours: the same sum, since
    // (1 - 0) p + 0 a = p and 0 p + 1 a = a for the raster pass's finite colours.
    vec3 c;
    if (shadowed == 0.0)
        c = imageLoad(g_phong, ip).rgb;
    else if (shadowed == 1.0)
        c = imageLoad(g_ambient, ip).rgb;
    else
        c = (1.0 - shadowed) * imageLoad(g_phong, ip).rgb + shadowed * imageLoad(g_ambient, ip).rgb;
    imageStore(final_image, ip, vec4(clamp(c, 0.0, 1.0), 1.0));
}
