#ifndef HVK_ORIGIN_GLSL
#define HVK_ORIGIN_GLSL
// Where a shadow ray starts: the G-buffer position pushed off its surface along the geometric
// normal n. ORIGIN (spec.glsl, HVK_ORIGIN_*) picks the rule; hybrid_vk/references/mirror.py mirrors
// both, the ulp rule bit for bit in float32.
#include "frame.glsl"
#include "spec.glsl"
#define ORIGIN_FIXED HVK_ORIGIN_FIXED  // p + frame.ray.x * n: one epsilon for the whole scene (1e-4 of its size)
#define ORIGIN_ULP HVK_ORIGIN_ULP      // Waechter & Binder 2019, see below

// Ulps each coordinate moves per unit of normal (Waechter & Binder's value). The G-buffer
// position is the raster pass's float32 interpolation of the triangle's corners; its distance
// from the true plane, measured on the thesis scenes (steps 1 and 3, scaled 1e-4..1e5, shifted
// 1e3..1e5), was at most 46 ulps of the point's largest coordinate, and this rule's push along
// n at least 5.5x that distance at every pixel; `hybridvk stability` (case 1, a tilted floor,
// shifted up to 1e4) re-measures both: at most 75 ulps, push at least 25x.
const float ORIGIN_ULPS = float(HVK_OFFSET_ULPS);

// Waechter & Binder, "A Fast and Robust Method for Avoiding Self-Intersection" (Ray Tracing
// Gems, ch. 6): move each coordinate by an integer number of ulps proportional to n, so the
// offset scales with the magnitude of the position. Near 0 ulps vanish while the position's
// error (which scales with the corners', not with p) does not: coordinates below frame.ray.z
// move by frame.ray.y * n instead, the same offset the ulp rule gives at frame.ray.z (both
// from the scene's largest coordinate on the host, so the rule is scale-invariant).
vec3 shadow_origin(vec3 p, vec3 n) {
    if (ORIGIN == ORIGIN_FIXED) return p + frame.ray.x * n;
    ivec3 of = ivec3(ORIGIN_ULPS * n);
    vec3 p_ulp = intBitsToFloat(floatBitsToInt(p) + mix(of, -of, lessThan(p, vec3(0.0))));
    precise vec3 p_abs = p + frame.ray.y * n;  // no fma: the reference rounds the product first
    return mix(p_ulp, p_abs, lessThan(abs(p), vec3(frame.ray.z)));
}
#endif
