#ifndef HVK_BVH_GLSL
#define HVK_BVH_GLSL
// BVH traversal (--accel bvh). Node layout: native/layouts.hpp BvhNode, 4 vec4 per node:
//   [0] left child box min, w = reference    [1] left box max, w = leaf triangle count
//   [2] right child box min, w = reference   [3] right box max, w = leaf triangle count
// A reference is a node index, or HVK_BVH_LEAF_BIT | first triangle; an interior child's count
// field holds its threaded entry's texel. The stack walk serves closest-hit rays (leaves tested as
// soon as their box is hit; of two interior children the nearer is visited first and the other
// pushed) and the certainly-lit cone (cone.glsl); any-hit rays walk the threaded entries behind the
// nodes (bvh_thread_walk, native/bvh_thread.hpp).
// The stack depth is guaranteed by the builder (native/bvh.hpp kBvhMaxDepth = HVK_BVH_STACK).
#include "frame.glsl"
#include "ranges.glsl"
#include "cone.glsl"

layout(set = 0, binding = HVK_BINDING_BVH_NODES, std430) readonly buffer BvhNodes { vec4 bvh[]; };
layout(set = 0, binding = HVK_BINDING_BVH_TEXELS) uniform textureBuffer bvh_texels;  // the same, 4 texels a node

const float BVH_MISS = 3.0e38;

// NODE_FETCH picks where nodes are read from; texel fetches measured faster on lavapipe
// (native/layouts.hpp BvhNode).
vec4 bvh_texel(uint i) { return NODE_FETCH == HVK_FETCH_TEXEL ? texelFetch(bvh_texels, int(i)) : bvh[i]; }

struct BvhNodePair {
    vec3 lmin, lmax, rmin, rmax;  // the two child boxes
    uint lref, rref;              // node index, or HVK_BVH_LEAF_BIT | first triangle
    uint lcount, rcount;          // leaf triangle counts; an interior child's: its threaded entry's texel
};

BvhNodePair bvh_node(uint node) {
    vec4 lmin = bvh_texel(4u * node), lmax = bvh_texel(4u * node + 1u);
    vec4 rmin = bvh_texel(4u * node + 2u), rmax = bvh_texel(4u * node + 3u);
    BvhNodePair n;
    n.lmin = lmin.xyz; n.lmax = lmax.xyz; n.rmin = rmin.xyz; n.rmax = rmax.xyz;
    n.lref = floatBitsToUint(lmin.w); n.rref = floatBitsToUint(rmin.w);
    n.lcount = floatBitsToUint(lmax.w); n.rcount = floatBitsToUint(rmax.w);
    return n;
}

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

const uint BVH_QUERY_RAY = 0u;   // the segment r, t in [0, tmax]: stop at a hit when any_hit
const uint BVH_QUERY_CONE = 1u;  // the cone k: stop when a leaf triangle meets it

// The one stack walk of both queries, from node `start` (0: the root; see trace_bvh). `query` is a
// constant at each call, so each caller's inlined copy keeps only its own tests. Returns true when a leaf stopped the walk; `exhausted` says
// whether every node was visited (false also when lavapipe's loop cap cut the loop).
bool bvh_walk(const uint query, uint start, Ray r, vec3 inv_d, LightCone k, bool any_hit, inout float tmax,
              inout uint hit_tri, inout bool found, inout uint tests, out bool exhausted) {
    uint stack[HVK_BVH_STACK];
    uint sp = 0u, node = start;
    exhausted = false;
    while (true) {
        BvhNodePair n = bvh_node(node);
        float tl = 0.0, tr = 0.0;  // the cone query has no order: left first
        bool visit_l, visit_r;
        if (query == BVH_QUERY_RAY) {
            if (COUNT_TESTS) g_box_tests += 2u;
            tl = box_entry(r.o, inv_d, n.lmin, n.lmax, tmax);
            tr = box_entry(r.o, inv_d, n.rmin, n.rmax, tmax);
            visit_l = tl < BVH_MISS;
            visit_r = tr < BVH_MISS;
        } else {
            // an empty leaf (the sibling of a root that is a leaf) holds nothing
            visit_l = ((n.lref & HVK_BVH_LEAF_BIT) == 0u || n.lcount > 0u) && box_meets_cone(n.lmin, n.lmax, k);
            visit_r = ((n.rref & HVK_BVH_LEAF_BIT) == 0u || n.rcount > 0u) && box_meets_cone(n.rmin, n.rmax, k);
        }
        if (visit_l && (n.lref & HVK_BVH_LEAF_BIT) != 0u) {
            uint first = n.lref & ~HVK_BVH_LEAF_BIT;
            if (query == BVH_QUERY_RAY ? test_range(r, first, n.lcount, any_hit, tmax, hit_tri, found, tests)
                                       : range_meets_cone(first, n.lcount, k))
                return true;
            visit_l = false;
        }
        if (visit_r && (n.rref & HVK_BVH_LEAF_BIT) != 0u) {
            uint first = n.rref & ~HVK_BVH_LEAF_BIT;
            if (query == BVH_QUERY_RAY ? test_range(r, first, n.rcount, any_hit, tmax, hit_tri, found, tests)
                                       : range_meets_cone(first, n.rcount, k))
                return true;
            visit_r = false;
        }
        if (visit_l && visit_r) {
            bool left_first = tl <= tr;
            stack[sp++] = left_first ? n.rref : n.lref;
            node = left_first ? n.lref : n.rref;
        } else if (visit_l) {
            node = n.lref;
        } else if (visit_r) {
            node = n.rref;
        } else {
            if (sp == 0u) {
                exhausted = true;
                break;
            }
            node = stack[--sp];
        }
    }
    return false;
}

// The any-hit walk, order-free and without a stack (Smits 1998, skip pointers; native/layouts.hpp
// BvhThreadEntry): from the threaded entry at texel `start` (frame.counts.w: the root) through its
// subtree. One box per step, the next entry where it is entered or a leaf, its skip where it is
// missed. The slab test and boxes are the pair walk's, so it tests the same leaves.
bool bvh_thread_walk(uint start, Ray r, vec3 inv_d, inout float tmax, inout uint hit_tri, inout bool found,
                     inout uint tests, out bool exhausted) {
    uint ref = floatBitsToUint(bvh_texel(start).w);
    uint end = (ref & HVK_BVH_LEAF_BIT) != 0u ? start + 2u : ref;
    uint t = start;
    exhausted = false;
    while (true) {
        vec4 lo = bvh_texel(t), hi = bvh_texel(t + 1u);
        if (COUNT_TESTS) g_box_tests++;
        bool enter = box_entry(r.o, inv_d, lo.xyz, hi.xyz, tmax) < BVH_MISS;
        ref = floatBitsToUint(lo.w);
        bool leaf = (ref & HVK_BVH_LEAF_BIT) != 0u;
        if (enter && leaf &&
            test_range(r, ref & ~HVK_BVH_LEAF_BIT, floatBitsToUint(hi.w), true, tmax, hit_tri, found, tests))
            return true;
        t = enter || leaf ? t + 2u : ref;
        if (t >= end) {
            exhausted = true;
            break;
        }
    }
    return false;
}

// The slab test's reciprocal direction. A zero direction component would give 0 * inf = NaN in
// the slab test when the origin lies on a slab; a tiny one of the same sign gives the same answer
// without the NaN.
vec3 slab_inverse(vec3 d) {
    vec3 safe_d = mix(d, mix(vec3(-1e-30), vec3(1e-30), greaterThanEqual(d, vec3(0.0))), lessThan(abs(d), vec3(1e-30)));
    return 1.0 / safe_d;
}

// The ray against the tree below node `start` (threaded: the entry at texel `thread_start`): the
// root (0, frame.counts.w), or a node below which the caller knows every leaf the ray can enter to
// lie (bundle.glsl's entry node; boxes nest, bvh.cpp). Any-hit rays take the threaded walk unless
// ANY_HIT_WALK asks for the stack.
bool trace_bvh(Ray r, uint start, uint thread_start, bool any_hit, inout float tmax, inout uint hit_tri,
               inout uint tests) {
    if (frame.dims.w == frame.counts.z) return false;  // nothing but the enclosure: no tree
    vec3 inv_d = slab_inverse(r.d);
    bool found = false, exhausted;
    LightCone unused;
    if (any_hit && ANY_HIT_WALK == HVK_WALK_THREADED ? bvh_thread_walk(thread_start, r, inv_d, tmax, hit_tri, found, tests, exhausted)
                : bvh_walk(BVH_QUERY_RAY, start, r, inv_d, unused, any_hit, tmax, hit_tri, found, tests, exhausted))
        return true;
    if (COUNT_TESTS && !exhausted) g_truncated = true;  // see ranges.glsl
    return found;
}

// True when no triangle in the BVH can meet the cone: every box on the way is tested, then each
// leaf triangle. A box holds its triangles (padded, bvh.cpp).
bool bvh_misses_cone(LightCone k) {
    if (frame.dims.w == frame.counts.z) return true;  // nothing but the enclosure: no tree
    Ray unused;
    float tmax = 0.0;
    uint hit_tri = 0u, tests = 0u;
    bool found = false, exhausted;
    if (bvh_walk(BVH_QUERY_CONE, 0u, unused, vec3(0.0), k, false, tmax, hit_tri, found, tests, exhausted))
        return false;
    return exhausted;  // false only when lavapipe's loop cap cut the loop: the rays decide
}
#endif
