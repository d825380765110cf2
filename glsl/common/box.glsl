#ifndef HVK_BOX_GLSL
#define HVK_BOX_GLSL
// The slab test of a ray against a box, conservative for the triangle tests (intersect.glsl): the
// BVH's nodes (bvh.glsl) and the grid's object boxes (accel_grid.glsl) are tested by it alike, the
// boxes padded outward on the host (native/bvh.cpp padded).
#include "intersect.glsl"

const float BVH_MISS = 3.0e38;

// 1 + 2 gamma(3), gamma(n) = n u / (1 - n u), u = 2^-24 (Ize 2013, "Robust BVH Ray Traversal",
// JCGT 2(2)): each slab distance (b - o) * inv_d carries at most three roundings (the
// subtraction, the reciprocal, the product), so scaling the far distances by this keeps every
// box the exact ray meets. With the host's outward padding of the stored boxes (native/bvh.cpp)
// no triangle that the watertight test would hit is ever culled by traversal. 1 + 2 gamma(3) =
// 1.00000035762793 lies between floats; this is the next float above it (1 + 4 * 2^-23).
const float BOX_FAR_SCALE = 1.0000004768371582;

// Entry distance of the ray into the box within [0, tmax], or BVH_MISS. With the watertight
// triangle test the far slab distances are scaled conservatively (see BOX_FAR_SCALE).
float box_entry(vec3 o, vec3 inv_d, vec3 lo, vec3 hi, float tmax) {
    vec3 t0 = (lo - o) * inv_d, t1 = (hi - o) * inv_d;
    vec3 tn = min(t0, t1), tf = max(t0, t1);
    if (INTERSECT == INTERSECT_WATERTIGHT) tf *= BOX_FAR_SCALE;
    float t_near = max(max(tn.x, tn.y), max(tn.z, 0.0));
    float t_far = min(min(tf.x, tf.y), min(tf.z, tmax));
    return t_near <= t_far ? t_near : BVH_MISS;
}

// The slab test's reciprocal direction. A zero direction component would give 0 * inf = NaN in
// the slab test when the origin lies on a slab; a tiny one of the same sign gives the same answer
// without the NaN.
vec3 slab_inverse(vec3 d) {
    vec3 safe_d = mix(d, mix(vec3(-1e-30), vec3(1e-30), greaterThanEqual(d, vec3(0.0))), lessThan(abs(d), vec3(1e-30)));
    return 1.0 / safe_d;
}
#endif
