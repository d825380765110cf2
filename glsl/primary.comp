#version 450
#extension GL_GOOGLE_include_directive : require
// Primary-ray pass (--primary ray): replaces the raster pass by closest-hit rays through each
// pixel centre, writing the same G-buffer the raster pass writes.
layout(local_size_x = 8, local_size_y = 8) in;
layout(constant_id = 1) const uint ACCEL = 0u;
layout(constant_id = 5) const uint NODE_FETCH = 0u;  // HVK_FETCH_*
layout(constant_id = 9) const uint INTERSECT = 0u;  // HVK_INTERSECT_*, see intersect.glsl
layout(constant_id = 14) const uint TRI_FETCH = 0u;  // HVK_FETCH_*, see intersect.glsl
const bool COUNT_TESTS = false;
#include "bindings.glsl"
#include "intersect.glsl"
#include "trace.glsl"
#include "shading.glsl"
layout(set = 0, binding = 1, rgba32f) uniform writeonly image2D g_position;
layout(set = 0, binding = 2, rgba32f) uniform writeonly image2D g_normal;
layout(set = 0, binding = 8, rgba32f) uniform writeonly image2D g_phong;
layout(set = 0, binding = 9, rgba32f) uniform writeonly image2D g_ambient;
void main() {
    uvec2 px = gl_GlobalInvocationID.xy;
    if (px.x >= frame.dims.x || px.y >= frame.dims.y) return;
    vec2 ndc = (vec2(px) + 0.5) / vec2(frame.dims.xy) * 2.0 - 1.0;  // row 0 is the top row
    vec3 o = frame.eye.xyz;
    vec3 d = frame.cam_forward.xyz + ndc.x * frame.cam_right.xyz - ndc.y * frame.cam_up.xyz;
    float t = 3.0e38;
    uint hit, tests = 0u;
    ivec2 ip = ivec2(px);
    if (!trace(o, d, false, false, t, hit, tests)) {
        imageStore(g_position, ip, vec4(0.0));
        imageStore(g_normal, ip, vec4(0.0));
        imageStore(g_phong, ip, vec4(0.0));
        imageStore(g_ambient, ip, vec4(0.0));
        return;
    }
    vec3 p = o + t * d;
    if (ACCEL == ACCEL_BVH) hit = bvh_ids[hit];  // BVH leaf order -> scene order
    vec3 n = facing_normal(tri_shading[2u * hit].xyz, p);
    vec3 albedo = tri_shading[2u * hit + 1u].xyz;
    imageStore(g_position, ip, vec4(p, 1.0));
    imageStore(g_normal, ip, vec4(n, 0.0));
    imageStore(g_phong, ip, vec4(phong(p, n, albedo), 1.0));
    imageStore(g_ambient, ip, vec4(frame.shading.x * albedo, 1.0));
}
