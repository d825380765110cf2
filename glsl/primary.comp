#version 450
#extension GL_GOOGLE_include_directive : require
#if HVK_VARIANT_ACCEL == 3  // HVK_ACCEL_RAYQUERY (extensions come before any code: common/accel_rayquery.glsl)
#extension GL_EXT_ray_query : require
#endif
// Primary-ray pass (--primary ray): replaces the raster pass by closest-hit rays through each
// pixel centre, writing the same G-buffer the raster pass writes. One compiled variant per accel
// mode (accel.glsl).
#include "spec.glsl"
layout(local_size_x = HVK_LOCAL_SIZE, local_size_y = HVK_LOCAL_SIZE) in;
#include "frame.glsl"
#include "accel.glsl"
#include "shading.glsl"
#include "tiles.glsl"
layout(set = 0, binding = HVK_BINDING_POSITION, rgba32f) uniform writeonly image2D g_position;
layout(set = 0, binding = HVK_BINDING_NORMAL, rgba32f) uniform writeonly image2D g_normal;
layout(set = 0, binding = HVK_BINDING_PHONG, rgba32f) uniform writeonly image2D g_phong;
layout(set = 0, binding = HVK_BINDING_AMBIENT, rgba32f) uniform writeonly image2D g_ambient;
// Per-triangle shading record: [0] geometric normal, [1] albedo (native/layouts.hpp TriShading).
layout(set = 0, binding = HVK_BINDING_TRI_SHADING, std430) readonly buffer TriShading { vec4 tri_shading[]; };
#if HVK_VARIANT_ACCEL >= 2  // HVK_ACCEL_BVH, _RAYQUERY, _GRID: hits name triangles in the structure's order
layout(set = 0, binding = HVK_BINDING_BVH_IDS, std430) readonly buffer BvhIds { uint bvh_ids[]; };
#endif
void main() {
    uvec2 first;
    if (!strided_tile(gl_WorkGroupSize.xy, first)) return;
    uvec2 px = first + gl_LocalInvocationID.xy;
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
#if HVK_VARIANT_ACCEL >= 2
    hit = bvh_ids[hit];  // the structure's order -> scene order
#endif
    vec3 n = facing_normal(tri_shading[2u * hit].xyz, p);
    vec3 albedo = tri_shading[2u * hit + 1u].xyz;
    imageStore(g_position, ip, vec4(p, 1.0));
    // normal.w 0: no receiver skip (shadow.comp receiver_clear; its premise was measured on the
    // raster pass's positions, where a ray's hit point strays with the eye's distance)
    imageStore(g_normal, ip, vec4(n, 0.0));
    imageStore(g_phong, ip, vec4(phong(p, n, albedo), 1.0));
    imageStore(g_ambient, ip, vec4(frame.shading.x * albedo, 1.0));
}
