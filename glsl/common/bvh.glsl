#ifndef HVK_BVH_GLSL
#define HVK_BVH_GLSL
// BVH traversal (--accel bvh). Node layout: native/layouts.hpp BvhNode, 4 vec4 per node:
//   [0] left child box min, w = reference    [1] left box max, w = leaf triangle count
//   [2] right child box min, w = reference   [3] right box max, w = leaf triangle count
// A reference is a node index, or BVH_LEAF | first triangle. Leaves are tested as soon as their
// box is hit; of two interior children the nearer is visited first and the other pushed.
// The stack depth is guaranteed by the builder (kBvhMaxDepth): a deeper tree is never built.
const uint BVH_STACK = 64u;
const uint BVH_LEAF = 0x80000000u;
const float BVH_MISS = 3.0e38;

#define FETCH_STORAGE 0u
#define FETCH_TEXEL 1u
// NODE_FETCH (a specialization constant of the pass) picks where nodes are read from; see the
// measurement in results/bvh-node-fetch.csv and the choice in native/layouts.hpp (BvhNode).
vec4 bvh_node(uint i) { return NODE_FETCH == FETCH_TEXEL ? texelFetch(bvh_texels, int(i)) : bvh[i]; }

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

bool trace_bvh(Ray r, bool any_hit, inout float tmax, inout uint hit_tri, inout uint tests) {
    if (frame.dims.w == frame.counts.z) return false;  // nothing but the enclosure: no tree
    // A zero direction component would give 0 * inf = NaN in the slab test when the origin lies
    // on a slab; a tiny one of the same sign gives the same answer without the NaN.
    vec3 d = r.d;
    vec3 safe_d = mix(d, mix(vec3(-1e-30), vec3(1e-30), greaterThanEqual(d, vec3(0.0))), lessThan(abs(d), vec3(1e-30)));
    vec3 inv_d = 1.0 / safe_d;
    uint stack[BVH_STACK];
    uint sp = 0u, node = 0u;
    bool found = false, exhausted = false;
    while (true) {
        vec4 lmin = bvh_node(4u * node), lmax = bvh_node(4u * node + 1u);
        vec4 rmin = bvh_node(4u * node + 2u), rmax = bvh_node(4u * node + 3u);
        uint lref = floatBitsToUint(lmin.w), rref = floatBitsToUint(rmin.w);
        float tl = box_entry(r.o, inv_d, lmin.xyz, lmax.xyz, tmax);
        float tr = box_entry(r.o, inv_d, rmin.xyz, rmax.xyz, tmax);
        bool visit_l = tl < BVH_MISS, visit_r = tr < BVH_MISS;
        if (visit_l && (lref & BVH_LEAF) != 0u) {
            if (test_range(r, lref & ~BVH_LEAF, floatBitsToUint(lmax.w), any_hit, tmax, hit_tri, found, tests))
                return true;
            visit_l = false;
        }
        if (visit_r && (rref & BVH_LEAF) != 0u) {
            if (test_range(r, rref & ~BVH_LEAF, floatBitsToUint(rmax.w), any_hit, tmax, hit_tri, found, tests))
                return true;
            visit_r = false;
        }
        if (visit_l && visit_r) {
            bool left_first = tl <= tr;
            stack[sp++] = left_first ? rref : lref;
            node = left_first ? lref : rref;
        } else if (visit_l) {
            node = lref;
        } else if (visit_r) {
            node = rref;
        } else {
            if (sp == 0u) {
                exhausted = true;
                break;
            }
            node = stack[--sp];
        }
    }
    if (COUNT_TESTS && !exhausted) g_truncated = true;  // see trace.glsl
    return found;
}
#endif
