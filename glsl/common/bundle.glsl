#ifndef HVK_BUNDLE_GLSL
#define HVK_BUNDLE_GLSL
// Bundle traversal (HVK_TRAVERSAL_BUNDLE, --accel bvh). The shadow rays of one subgroup's pixels
// run from nearby origins to one light ball: they fill a narrow shaft. The tree is walked once
// for the shaft, every lane doing the same work (Haines & Wallace 1994, "Shaft culling for
// efficient ray-cast radiosity": cull the hierarchy against the shaft into a candidate list,
// then cast each ray against the candidates only), and the leaves it reaches are listed; each
// ray then tests every listed leaf's box and, where its box is entered, its triangles, with the
// very slab test and triangle test its own walk would use (bvh.glsl, intersect.glsl).
//
// Why this gives each ray exactly the answer of its own walk (any-hit, tmax = 1 until the first
// hit): a ray's walk tests the triangles of every leaf whose box and all of whose ancestors'
// boxes its slab test enters. The stored boxes nest in float (the host pads each box by a
// multiple of its own largest coordinate, bvh.cpp: a child's padded corners lie inside its
// parent's), and the slab test is monotone in the box's corners (every operation is a correctly
// rounded, monotone one), so entering a leaf's box implies entering every ancestor's: the walk
// tests exactly the leaves whose own box the ray enters. Where the slab test enters a box, the
// exact segment passes within a few ulps of the bundle's coordinates of it, so the shaft (below,
// widened by SHAFT_ULPS) never culls such a leaf. So each ray tests the same triangles with the
// same test: the same blocked or not, whatever the order. A bundle whose leaves overflow
// BUNDLE_CAPACITY falls back to each ray's own walk: never wrong, only slower.
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_KHR_shader_subgroup_vote : require
#extension GL_KHR_shader_subgroup_ballot : require
#include "frame.glsl"
#include "ranges.glsl"
#include "cone.glsl"
#include "bvh.glsl"

// Rounding slack, relative to the largest coordinate involved (2^-17, 128 ulps): the rays' slab
// tests (three roundings of t each, so the segment point they accept lies within ~16 ulps of the
// box), the rounding of the segment's direction, and of the dot products below (3 ulps each). A
// safety factor of about 3 over those.
const float SHAFT_ULPS = 7.62939453125e-6;
// Planes besides the shaft's box: BUNDLE_BOUND == HVK_BUNDLE_BOUND_FRUSTUM, around the shaft's
// axis (directions 45 degrees apart) and tilted with its taper, as a frustum's sides.
const uint SHAFT_PLANES = 8u;
const float SHAFT_DIAG = 0.70710678118654752;
const vec2 SHAFT_DIRS[SHAFT_PLANES] = vec2[](vec2(1.0, 0.0), vec2(SHAFT_DIAG, SHAFT_DIAG), vec2(0.0, 1.0),
                                             vec2(-SHAFT_DIAG, SHAFT_DIAG), vec2(-1.0, 0.0),
                                             vec2(-SHAFT_DIAG, -SHAFT_DIAG), vec2(0.0, -1.0),
                                             vec2(SHAFT_DIAG, -SHAFT_DIAG));

// BUNDLE_BOUND == HVK_BUNDLE_BOUND_KDOP: the same number of planes with fixed normals, the cube's
// corner directions, which with the box make a 14-DOP (Klosowski et al. 1998, k-DOPs).
const float KDOP_C = 0.57735026918962576;
const vec3 KDOP_DIRS[SHAFT_PLANES] = vec3[](vec3(KDOP_C, KDOP_C, KDOP_C), vec3(KDOP_C, KDOP_C, -KDOP_C),
                                            vec3(KDOP_C, -KDOP_C, KDOP_C), vec3(KDOP_C, -KDOP_C, -KDOP_C),
                                            vec3(-KDOP_C, KDOP_C, KDOP_C), vec3(-KDOP_C, KDOP_C, -KDOP_C),
                                            vec3(-KDOP_C, -KDOP_C, KDOP_C), vec3(-KDOP_C, -KDOP_C, -KDOP_C));

// subgroupAny, for the bundle's loops (uniform control flow: every lane active). lavapipe runs a
// vote as a scalar loop over the lanes through the stack (the step-5 JIT profile: a loop of 8
// compares and moves at each of the list's votes), a broadcast from a constant lane as a register
// move; so with its subgroups of 8 the vote is 8 broadcasts. Other subgroup sizes take the vote.
bool bundle_any(bool x) {
    if (gl_SubgroupSize != 8u) return subgroupAny(x);
    uint v = x ? 1u : 0u;
    return (subgroupBroadcast(v, 0u) | subgroupBroadcast(v, 1u) | subgroupBroadcast(v, 2u) | subgroupBroadcast(v, 3u) |
            subgroupBroadcast(v, 4u) | subgroupBroadcast(v, 5u) | subgroupBroadcast(v, 6u) | subgroupBroadcast(v, 7u)) != 0u;
}

// The convex hull of every segment from a casting lane's origin to the light ball, bounded by its
// box and SHAFT_PLANES half-spaces m . x <= d, one a lane: lane i holds plane i % SHAFT_PLANES (the
// walk needs 8 lanes, bundle_collect). Spread so, a box's 8 plane tests are one vector operation
// where every lane would otherwise repeat all 8, and the shaft takes 4 registers, not 32.
struct Shaft {
    vec3 lo, hi;
    vec3 m;
    float d;
};

// The candidate list, spread over the subgroup's first 8 lanes: lane j holds word j of each
// listed leaf's two texels as the node stores them (lo.xyz, first triangle with the leaf bit,
// hi.xyz, triangle count), and a leaf is read back with 8 broadcasts from constant lanes. On
// lavapipe a private array is an inline gather, a broadcast a register move, where a texel fetch
// is a call into the sampler; a leaf costs one word a lane instead of eight.
float bundle_words[BUNDLE_CAPACITY];
uint bundle_count = 0u;

// Appends the leaf whose texels are lo, hi (the same in every lane).
void bundle_append(vec4 lo, vec4 hi) {
    uint j = gl_SubgroupInvocationID & 7u;
    vec4 texel = j < 4u ? lo : hi;
    bundle_words[bundle_count++] = texel[j & 3u];
}

// Leaf c of the list: its texels.
void bundle_leaf(uint c, out vec4 lo, out vec4 hi) {
    float w = bundle_words[c];
    lo = vec4(subgroupBroadcast(w, 0u), subgroupBroadcast(w, 1u), subgroupBroadcast(w, 2u), subgroupBroadcast(w, 3u));
    hi = vec4(subgroupBroadcast(w, 4u), subgroupBroadcast(w, 5u), subgroupBroadcast(w, 6u), subgroupBroadcast(w, 7u));
}
uint g_shaft_tests = 0u;  // counting variant: the walk's box-shaft tests
// The deepest node below which lie all the leaves that meet the shaft: where a bundle that
// overflowed starts its rays' own walks (Reshetov, Soupikov & Hurley 2005, "Multi-level ray
// tracing algorithm": an entry point shared by a beam). Exact: a ray's walk from the root tests a
// leaf only if the ray enters its box, and every such box meets the shaft (see above), so the
// walk from the entry tests the same leaves.
uint bundle_entry = 0u;
uint bundle_thread_entry = 0u;  // the entry's threaded entry (bvh.glsl bvh_thread_walk)

// Called by every lane of the subgroup (uniform control flow), at least one of them with rays;
// [lo, hi] is the box of the lane's casting origins (empty: lo > hi). The normals are a choice:
// around the axis from the origins' centre to the light, tilted to touch both the origins'
// bounding ball and the light's, so the planes follow the shaft's taper. The offsets are not:
// each is the largest m . x over the origins' box and the light's ball, so every segment lies
// inside whatever the normals.
Shaft make_shaft(vec3 lo, vec3 hi) {
    lo = subgroupMin(lo);
    hi = subgroupMax(hi);
    vec3 c = 0.5 * (lo + hi);
    float rho = 0.5 * length(hi - lo);
    vec3 centre = frame.light.xyz;
    float r = frame.light.w;
    vec3 cl = centre - c;
    float dist = length(cl);
    // The samplers' points lie in the ball up to rounding: cone.glsl's margins, which the
    // certainly-lit skip's tests hold to at grazing light and extreme scales.
    float mag = max(max(max_abs(lo), max_abs(hi)), max_abs(centre) + r);
    float rl = r * CONE_GROW + CONE_SIN_SLACK * (dist + rho + r) + CONE_ULPS * mag;
    float g = SHAFT_ULPS * (mag + rl);
    Shaft s;
    s.lo = min(lo, centre - rl) - g;
    s.hi = max(hi, centre + rl) + g;
    vec3 w = dist > 0.0 ? cl / dist : vec3(0.0, 0.0, 1.0);
    // Orthonormal basis around w without a division by zero (Duff et al. 2017), as samplers.glsl.
    float sgn = w.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (sgn + w.z);
    float b = w.x * w.y * a;
    vec3 t1 = vec3(1.0 + sgn * w.x * w.x * a, sgn * b, -sgn * w.x);
    vec3 t2 = vec3(b, sgn + w.y * w.y * a, -w.y);
    // A plane touching the balls (c, rho) and (centre, rl) on the same side has m . w = (rho - rl) / dist.
    float sn = dist > 0.0 ? clamp((rho - rl) / dist, -1.0, 1.0) : 0.0;
    float cs = sqrt(max(0.0, 1.0 - sn * sn));
    uint k = gl_SubgroupInvocationID % SHAFT_PLANES;
    vec3 m = BUNDLE_BOUND == HVK_BUNDLE_BOUND_KDOP ? KDOP_DIRS[k]
                                                   : cs * (SHAFT_DIRS[k].x * t1 + SHAFT_DIRS[k].y * t2) + sn * w;
    s.m = m;
    // The origins' box's corner farthest along m, and the ball's; |m|_1 <= sqrt(3) |m| < 2
    // bounds the rounding of a dot product with m.
    vec3 far = mix(lo, hi, greaterThan(m, vec3(0.0)));
    s.d = max(dot(m, far), dot(m, centre) + rl * length(m)) + 2.0 * g;
    return s;
}

// False only when the box lies wholly outside the shaft (up to the rounding of its own corners'
// dot products, SHAFT_ULPS of its largest coordinate): the n-vertex test, each lane its own plane.
// The box is the same in every lane (uniform control flow, bundle_collect).
bool box_meets_shaft(vec3 lo, vec3 hi, Shaft s) {
    if (any(greaterThan(lo, s.hi)) || any(lessThan(hi, s.lo))) return false;
    float slack = 2.0 * SHAFT_ULPS * max(max_abs(lo), max_abs(hi));
    vec3 near = mix(hi, lo, greaterThan(s.m, vec3(0.0)));  // the corner least along m
    return !bundle_any(dot(s.m, near) - slack > s.d);  // as the plane-by-plane test, NaN included
}

// A node, read by the subgroup together: lanes 0-3 fetch its four texels in one fetch and every
// lane takes them from there (subgroupBroadcast of a constant lane: a register move on lavapipe).
// Needs uniform control flow and a subgroup of at least 4 lanes, all active (the host checks).
BvhNodePair bvh_node_subgroup(uint node) {
    vec4 t = bvh_texel(4u * node + (gl_SubgroupInvocationID & 3u));
    vec4 lmin = subgroupBroadcast(t, 0u), lmax = subgroupBroadcast(t, 1u);
    vec4 rmin = subgroupBroadcast(t, 2u), rmax = subgroupBroadcast(t, 3u);
    BvhNodePair n;
    n.lmin = lmin.xyz; n.lmax = lmax.xyz; n.rmin = rmin.xyz; n.rmax = rmax.xyz;
    n.lref = floatBitsToUint(lmin.w); n.rref = floatBitsToUint(rmin.w);
    n.lcount = floatBitsToUint(lmax.w); n.rcount = floatBitsToUint(rmax.w);
    return n;
}

// One walk of the tree for the shaft, the same in every lane: lists the leaves whose boxes meet
// it. False when they would overflow BUNDLE_CAPACITY (the rays then walk the tree each).
bool bundle_collect(Shaft s) {
    bundle_count = 0u;
    bundle_entry = 0u;
    bundle_thread_entry = frame.counts.w;
    if (gl_SubgroupSize < 8u) return false;  // the list needs 8 lanes (bundle_words)
    if (frame.dims.w == frame.counts.z) return true;  // nothing but the enclosure: no tree
    uint stack[HVK_BVH_STACK];
    uint sp = 0u, node = 0u;
    bool exhausted = false, settled = false;
    while (true) {
        BvhNodePair n = bvh_node_subgroup(node);
        if (COUNT_TESTS) g_shaft_tests += 2u;
        bool leaf_l = (n.lref & HVK_BVH_LEAF_BIT) != 0u, leaf_r = (n.rref & HVK_BVH_LEAF_BIT) != 0u;
        // an empty leaf (the sibling of a root that is a leaf) holds nothing
        bool visit_l = (!leaf_l || n.lcount > 0u) && box_meets_shaft(n.lmin, n.lmax, s);
        bool visit_r = (!leaf_r || n.rcount > 0u) && box_meets_shaft(n.rmin, n.rmax, s);
        // Down from the root, while the walk goes on in one interior child only, every leaf that
        // meets the shaft lies below that child: it becomes the entry.
        if (!settled && visit_l != visit_r && !(visit_l ? leaf_l : leaf_r)) {
            bundle_entry = visit_l ? n.lref : n.rref;
            bundle_thread_entry = visit_l ? n.lcount : n.rcount;  // an interior child's count: its entry
        } else
            settled = true;
        if (visit_l && leaf_l) {
            if (bundle_count == BUNDLE_CAPACITY) return false;
            bundle_append(vec4(n.lmin, uintBitsToFloat(n.lref)), vec4(n.lmax, uintBitsToFloat(n.lcount)));
            visit_l = false;
        }
        if (visit_r && leaf_r) {
            if (bundle_count == BUNDLE_CAPACITY) return false;
            bundle_append(vec4(n.rmin, uintBitsToFloat(n.rref)), vec4(n.rmax, uintBitsToFloat(n.rcount)));
            visit_r = false;
        }
        if (visit_l && visit_r) {
            stack[sp++] = n.rref;
            node = n.lref;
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
    if (COUNT_TESTS && !exhausted) g_truncated = true;  // see ranges.glsl
    return true;
}

// Rays a lane tests together against each listed leaf: one fetch of a leaf's box and of each of
// its triangles serves them all.
const uint BUNDLE_CHUNK = SPP < 4u ? SPP : 4u;

// Shadow segments r[j].o + t r[j].d, t in (0, 1), for the bits j of `live`, against the enclosure
// (unless skipped) and the listed leaves: the bits of the blocked ones. Each ray gets the tests
// trace() (accel_bvh.glsl) gives it on the leaves its own walk reaches, and stops at its first hit.
// Called in uniform control flow (a lane without rays passes live = 0): the loops are the same in
// every lane, so a triangle is read by the subgroup together.
uint bundle_trace(Ray r[BUNDLE_CHUNK], uint live, bool skip_enclosure, inout uint tests) {
    uint blocked = 0u;
    uint skipped = skip_enclosure ? frame.counts.y : 0u;
    uint enclosure = frame.counts.z - min(skipped, frame.counts.z);
    vec3 inv_d[BUNDLE_CHUNK];
    for (uint j = 0u; j < BUNDLE_CHUNK; ++j) {
        inv_d[j] = slab_inverse(r[j].d);
        float tmax = 1.0;
        uint hit;
        bool found = false;
        if (enclosure > 0u && ((live >> j) & 1u) != 0u &&
            test_range(r[j], skipped, enclosure, true, tmax, hit, found, tests))
            blocked |= 1u << j;
    }
    live &= ~blocked;
    uint c, hit_c = 0xffffffffu;
    for (c = 0u; c < bundle_count; ++c) {
        if (!bundle_any(live != 0u)) break;
        vec4 lo, hi;
        bundle_leaf(c, lo, hi);
        uint enter = 0u;
        for (uint j = 0u; j < BUNDLE_CHUNK; ++j)
            if (((live >> j) & 1u) != 0u && box_entry(r[j].o, inv_d[j], lo.xyz, hi.xyz, 1.0) < BVH_MISS)
                enter |= 1u << j;
        if (COUNT_TESTS) g_box_tests += bitCount(live);
        if (!bundle_any(enter != 0u)) continue;
        uint first = floatBitsToUint(lo.w) & ~HVK_BVH_LEAF_BIT, end = first + floatBitsToUint(hi.w);
        uint i;
        for (i = first; i < end; ++i) {
            // lanes 0-2 read the triangle's three corners in one fetch, as bvh_node_subgroup
            vec4 corner = vec4(tri_corner(3u * i + gl_SubgroupInvocationID % 3u), 0.0);
            vec3 v0 = subgroupBroadcast(corner, 0u).xyz, v1 = subgroupBroadcast(corner, 1u).xyz;
            vec3 v2 = subgroupBroadcast(corner, 2u).xyz;
            for (uint j = 0u; j < BUNDLE_CHUNK; ++j) {
                float t;
                if (((enter >> j) & 1u) == 0u) continue;
                if (COUNT_TESTS) tests++;
                if (hit_corners(r[j], v0, v1, v2, 1.0, t)) {
                    enter &= ~(1u << j);
                    blocked |= 1u << j;
                    hit_c = min(hit_c, c);
                }
            }
        }
        if (COUNT_TESTS && i < end) g_truncated = true;
        live &= ~blocked;
    }
    if (COUNT_TESTS && c < bundle_count && !subgroupAll(live == 0u)) g_truncated = true;
    // Occluder cache (Haines & Greenberg 1986, the "shadow cache"): the first leaf that blocked a
    // ray moves to the front of the list, so the next rays of the bundle try it first. Exact: an
    // any-hit answer does not depend on the order of the tests.
    uint hot = subgroupMin(hit_c);
    if (hot != 0xffffffffu && hot != 0u) {
        float front = bundle_words[0];
        bundle_words[0] = bundle_words[hot];
        bundle_words[hot] = front;
    }
    return blocked;
}
#endif
