#ifndef HVK_RNG_GLSL
#define HVK_RNG_GLSL
// Per-pixel, per-sample random numbers with no shared table: pcg4d of (x, y, sample, seed).
// Jarzynski & Olano, "Hash Functions for GPU Rendering", JCGT 2020. hybrid_vk/references/mirror.py
// implements the same integer hash so the CPU reference can rebuild every sample point.
uvec4 pcg4d(uvec4 v) {
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.w; v.y += v.z * v.x; v.z += v.x * v.y; v.w += v.y * v.z;
    v ^= v >> 16u;
    v.x += v.y * v.w; v.y += v.z * v.x; v.z += v.x * v.y; v.w += v.y * v.z;
    return v;
}

// Top 24 bits -> [0, 1): exactly representable in float32.
vec3 unit_floats(uvec4 h) { return vec3(h.xyz >> 8u) * (1.0 / 16777216.0); }

#endif
