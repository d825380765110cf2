#version 450
#extension GL_GOOGLE_include_directive : require
#if HVK_VARIANT_ACCEL == 3  // HVK_ACCEL_RAYQUERY (extensions come before any code: common/accel_rayquery.glsl)
#extension GL_EXT_ray_query : require
#endif
// Shadow pass: SPP rays per pixel from the surface point to points on the light drawn by SAMPLER
// (samplers.glsl); the shadow factor is the fraction blocked. Reads the G-buffer and the
// triangles (through the accel mode's structure, accel.glsl) only. One compiled variant per accel
// mode; the rest of the configuration is specialization constants (spec.glsl).
// HVK_SHADOW_AUX (a compiled variant, built only for a frame with a denoiser): also writes, per
// pixel, what the denoise pass needs (shadow_aux below); the plain variant compiles none of it.
// Workgroup shape from the host (hvk_config.shadow_group_*, default 8x8: a multiple of the 8-lane
// SIMD width; the other shapes measured no faster, docs/decisions.md).
#include "spec.glsl"
layout(local_size_x_id = HVK_SPEC_GROUP_X, local_size_y_id = HVK_SPEC_GROUP_Y) in;
#include "frame.glsl"
#include "samplers.glsl"
#include "origin.glsl"
#include "accel.glsl"
#include "lit.glsl"
#include "tiles.glsl"
layout(set = 0, binding = HVK_BINDING_POSITION, rgba32f) uniform readonly image2D g_position;
layout(set = 0, binding = HVK_BINDING_NORMAL, rgba32f) uniform readonly image2D g_normal;
layout(set = 0, binding = HVK_BINDING_SHADOW, r32f) uniform writeonly image2D shadow_factor;
layout(set = 0, binding = HVK_BINDING_TEST_COUNTS, std430) buffer TestCounts { uint test_count[]; };
#ifdef HVK_SHADOW_AUX
// x blocked count, y rays cast, z variance estimate of the factor, w nearest blocker's distance
// from the ray origin in world units (-1: none seen, or NEAREST_BLOCKER off). A light point
// behind the receiver's tangent plane counts as blocked but has no blocker distance.
layout(set = 0, binding = HVK_BINDING_SHADOW_AUX, rgba32f) uniform writeonly image2D shadow_aux;
// On: every ray asks for its closest hit, so the smallest distance over the pixel's rays is the
// nearest blocker's; a first-hit answer (any_hit) stops at whichever hit the traversal meets
// first, which NRD's SIGMA documentation warns overestimates penumbrae. Its cost is charged to
// the denoiser (the shadow pass of a denoised frame runs this variant).
layout(constant_id = HVK_SPEC_NEAREST_BLOCKER) const bool NEAREST_BLOCKER = false;
const bool ANY_HIT = !NEAREST_BLOCKER;
const float NO_BLOCKER = 3.0e38;  // Aux.nearest before any blocker

// The variance estimate's two halves of a pixel's samples. For Sobol points and power-of-two
// stratified samples (visited in Sobol order, samplers.glsl) the first half is a (0, m-1, 2)-net and
// so is the second: each half covers the whole light, and their disagreement measures the
// estimate's noise. Stratified in row order (spp not a power of two): the two colours of a
// checkerboard of strata. Independent samplers: any split.
bool in_first_half(uint s) {
    if (SAMPLER == SAMPLER_STRATIFIED && (SPP & (SPP - 1u)) != 0u) return ((s % STRATA_X + s / STRATA_X) & 1u) == 0u;
    return s < SPP / 2u;
}

// Variance of the mean of n = n_a + n_b samples from the means a and b of its two halves: for
// independent samples E[(a - b)^2] = var (1/n_a + 1/n_b), so (a - b)^2 n_a n_b / n^2 estimates
// var / n without bias; for a net's two halves, which are negatively correlated, it stays an
// estimate of the right order, where p (1 - p) / n overstates the error of low-discrepancy points.
float half_set_variance(float blocked, float blocked_a, float n_a, float n) {
    float n_b = n - n_a;
    if (n_a == 0.0 || n_b == 0.0) return 0.0;
    float d = blocked_a / n_a - (blocked - blocked_a) / n_b;
    return d * d * n_a * n_b / (n * n);
}
shared float lane_nearest[SAMPLE_LANES ? HVK_LANE_SLOTS : 1];
#else
const bool ANY_HIT = true;
#endif

// What a pixel's rays tell a denoiser (HVK_SHADOW_AUX; the plain variant never touches it): the
// first half's blocked count and rays (in_first_half), and the nearest blocker's distance.
struct Aux {
    float blocked_a, n_a, nearest;
};

// Sample s was cast (or counted blocked behind the receiver: then `dist` < 0, no blocker distance).
void aux_sample(inout Aux a, uint s, bool blocked, float dist) {
#ifdef HVK_SHADOW_AUX
    bool first_half = in_first_half(s);
    a.n_a += first_half ? 1.0 : 0.0;
    a.blocked_a += first_half && blocked ? 1.0 : 0.0;
    if (NEAREST_BLOCKER && blocked && dist >= 0.0) a.nearest = min(a.nearest, dist);
#endif
}
// SAMPLE_LANES: each invocation casts one of its pixel's SPP rays, the pixel's samples in
// neighbouring lanes (the host widens the workgroup's x by SPP), and lane 0 of each pixel sums
// them through shared memory. Off (the default: measured slower but at the largest scenes,
// docs/decisions.md): one invocation casts all SPP rays of its pixel.
shared uint lane_blocked[SAMPLE_LANES ? HVK_LANE_SLOTS : 1];
shared uint lane_tests[SAMPLE_LANES ? HVK_LANE_SLOTS : 1];
// counting: g_box_tests, g_walk_* (the timed variant keeps one slot: no shared memory for counts)
shared uvec3 lane_box_tests[SAMPLE_LANES && COUNT_TESTS ? HVK_LANE_SLOTS : 1];

#ifdef HVK_ACCEL_BUNDLES
const bool BUNDLES = TRAVERSAL == HVK_TRAVERSAL_BUNDLE;  // bundle.glsl
#else
const bool BUNDLES = false;
#endif

// A pixel's surface point p (hit: there is one), its normal n and its rays' origin o; `object`:
// k + 1 where object k lies wholly behind the plane of p's triangle as n faces (raster.frag), else 0
// (and always 0 with primary rays: primary.comp).
struct Surface {
    vec3 p, n, o;
    bool hit;
    uint object;
};

Surface surface_at(ivec2 ip) {
    vec4 position = imageLoad(g_position, ip);
    vec4 normal = imageLoad(g_normal, ip);
    Surface s;
    s.p = position.xyz;
    s.hit = position.w != 0.0;
    s.n = normal.xyz;
    s.object = uint(normal.w);
    s.o = shadow_origin(s.p, s.n);
    return s;
}

// The receiver skip (HVK_ACCEL_RECEIVER_SKIP): the ray to light point x may leave out the receiver's
// own object where the segment lies wholly in front of the receiver's plane (along its normal n)
// by more than that object's corners may (native/receiver_faces.hpp: 1/HVK_RECEIVER_MARGIN_DIVISOR
// of the least push the ulp rule gives the triangle): then no triangle of the object meets the
// segment. The premise is the origin rule's own: its push o - p is several times the G-buffer p's
// distance from its triangle (origin.glsl, measured on the raster pass's G-buffer, so primary.comp
// names no object). So o clears the margin, and x does where it lies HVK_RECEIVER_LIGHT_PUSHES
// pushes in front of p, past the rounding of x - p and of the dot product. The gap left between
// the segment and the object is then most of a push, many ulps of the receiver's coordinates,
// where the watertight test's rounding of an object corner's distance is about one ulp of it. With
// the ulp rule, whose push the host bounded, and the watertight test alone (Moller-Trumbore's
// self-hits near edges are what `hybridvk stability` measures).
const bool RECEIVER_SKIP = INTERSECT == INTERSECT_WATERTIGHT && ORIGIN == ORIGIN_ULP;
const float ROUNDING = 2.0e-6;  // of |n| |x - p|: 4 ulps of the subtraction and the dot product, with margin
bool receiver_clear(Surface q, vec3 x) {
    float push = dot(q.n, q.o - q.p);
    vec3 to_x = x - q.p;
    return push > 0.0 &&
           dot(q.n, to_x) > float(HVK_RECEIVER_LIGHT_PUSHES) * push + ROUNDING * length(q.n) * length(to_x);
}

const uint PIXEL_CASTS = 0u;    // rays to cast
const uint PIXEL_EMPTY = 1u;    // no surface, no rays: factor 0
const uint PIXEL_BEHIND = 2u;   // the horizon skip: factor 1 with no rays
const uint PIXEL_LIT = 3u;      // the certainly-lit skip: factor 0 with no rays

uint pixel_kind(bool inside, Surface s) {
    if (!inside || !s.hit) return PIXEL_EMPTY;
    // The whole light ball lies behind the surface's tangent plane: every sample does (rule
    // below), so the factor is 1 with no rays.
    if (SKIP_HORIZON && dot(s.n, frame.light.xyz - s.p) <= -frame.light.w) return PIXEL_BEHIND;
    if (SKIP_LIT && certainly_lit(s.p, s.n, s.o)) return PIXEL_LIT;  // nothing can block any sample
    return PIXEL_CASTS;
}

// Counting variant: after a per-ray walk (g_box_tests was `before` when it began), its SIMD use
// (ranges.glsl g_walk_slots). Subgroup operations in non-uniform control flow take the active
// lanes: those walking now.
void count_walk(uint before) {
#ifdef HVK_ACCEL_BUNDLES
    if (!COUNT_TESTS) return;
    uint mine = g_box_tests - before;
    g_walk_box_tests += mine;
    uint most = subgroupMax(mine);
    if (subgroupElect()) g_walk_slots += most * gl_SubgroupSize;
#endif
}

// Samples [first, end) of pixel px, each traced by its own walk: the blocked count. `stopped`:
// adaptive sampling stopped after its first round.
float cast_rays(uvec2 px, Surface q, uint first, uint end, inout uint tests, out bool stopped, inout Aux aux) {
#ifdef HVK_ACCEL_RECEIVER_SKIP
    vec4 receiver = RECEIVER_SKIP ? receiver_sphere(q.object) : NO_SPHERE;
#endif
    float blocked = 0.0;
    stopped = false;
    uint s;
    for (s = first; s < end; ++s) {
        if (ADAPTIVE > 0u && s == ADAPTIVE && (blocked == 0.0 || blocked == float(ADAPTIVE))) {
            stopped = true;  // the first round agrees: no more rays (this can miss thin penumbrae)
            break;
        }
        vec3 x = light_point(px, s, frame.dims.z, q.o, frame.light.xyz, frame.light.w);
        // A light point behind the receiver's tangent plane is hidden by the receiver itself:
        // the segment from p enters the surface at once. Traced from the lifted origin o it
        // could slip past a nearby edge (at grazing light, even far from it): a light leak.
        // The converged reference defines the true factor the same way.
        if (dot(q.n, x - q.p) <= 0.0) {
            blocked += 1.0;
            aux_sample(aux, s, true, -1.0);
            continue;
        }
        vec3 d = x - q.o;
        float tmax = 1.0;  // the segment ends at its light point
        uint hit;
        // HVK_SKIP_ENCLOSURE: frame.counts.y is 0 unless the host proved the skip exact.
#ifdef HVK_ACCEL_RECEIVER_SKIP
        g_receiver_sphere = receiver != NO_SPHERE && receiver_clear(q, x) ? receiver : NO_SPHERE;
#endif
        uint before = g_box_tests;
        bool blocks = trace(q.o, d, ANY_HIT, true, tmax, hit, tests);
        count_walk(before);
        blocked += blocks ? 1.0 : 0.0;
        aux_sample(aux, s, blocks, tmax * length(d));
    }
    if (COUNT_TESTS && s < end && !stopped) g_truncated = true;
    return blocked;
}

#ifdef HVK_ACCEL_BUNDLES
// The same samples of pixel px (all SPP, if `casts`), BUNDLE_CHUNK at a time (never across adaptive
// sampling's first round): the blocked count. `bundled` (the same in every lane): against the
// bundle's leaves, in uniform control flow (every lane of the subgroup calls this, with rays or
// not); otherwise each ray walks the tree itself, from the bundle's entry node.
float cast_rays_bundled(uvec2 px, Surface q, bool casts, bool bundled, inout uint tests, out bool stopped,
                        inout Aux aux) {
    float blocked = 0.0;
    stopped = false;
    // The occluder cache of a pixel whose bundle overflowed: the triangle that blocked its last
    // blocked ray is tested first (Haines & Greenberg's shadow cache, 1986). Exact only where a
    // hit the cache finds is one the walk would find too: any-hit rays with the watertight test,
    // whose walk culls no box holding a triangle that test hits (BOX_FAR_SCALE, bvh.glsl).
    const bool OCCLUDER_CACHE = ANY_HIT && INTERSECT == INTERSECT_WATERTIGHT;
    uint occluder = NO_TRIANGLE;
    uint first;
    for (first = 0u; first < SPP;) {
        if (casts && ADAPTIVE > 0u && first == ADAPTIVE && (blocked == 0.0 || blocked == float(ADAPTIVE)))
            stopped = true;  // as in cast_rays; the lane takes part without rays
        uint end = min(first + BUNDLE_CHUNK, ADAPTIVE > 0u && first < ADAPTIVE ? ADAPTIVE : SPP);
        Ray r[BUNDLE_CHUNK];
        uint live = 0u;
        for (uint j = 0u; j < BUNDLE_CHUNK; ++j) {
            uint s = first + j;
            vec3 x = light_point(px, min(s, SPP - 1u), frame.dims.z, q.o, frame.light.xyz, frame.light.w);
            r[j] = make_ray(q.o, x - q.o);
            if (!casts || stopped || s >= end) continue;
            if (dot(q.n, x - q.p) <= 0.0) {
                blocked += 1.0;  // behind the receiver, as in cast_rays
                aux_sample(aux, s, true, -1.0);
                continue;
            }
            live |= 1u << j;
        }
        // The list answers "any hit"; the nearest blocker (a denoiser's closest hits) needs each
        // ray's own walk, from the bundle's entry node as after an overflow: exact either way.
        if (bundled && ANY_HIT) {
            uint hits = bundle_trace(r, live, true, tests);
            blocked += float(bitCount(hits));
            for (uint j = 0u; j < BUNDLE_CHUNK; ++j)
                if (((live >> j) & 1u) != 0u) aux_sample(aux, first + j, ((hits >> j) & 1u) != 0u, -1.0);
        } else {
            for (uint j = 0u; j < BUNDLE_CHUNK; ++j) {
                float tmax = 1.0;
                uint hit;
                if (((live >> j) & 1u) == 0u) continue;
                float t;
                bool tries_cache = OCCLUDER_CACHE && occluder != NO_TRIANGLE;
                if (COUNT_TESTS && tries_cache) tests++;
                bool cached = tries_cache && hit_triangle(r[j], occluder, tmax, t);
                uint before = g_box_tests;
                bool blocks = cached || trace_from(bundle_entry, bundle_thread_entry, r[j].o, r[j].d, ANY_HIT, true, tmax, hit, tests);
                count_walk(before);
                if (blocks && !cached) occluder = hit;
                blocked += blocks ? 1.0 : 0.0;
                aux_sample(aux, first + j, blocks, tmax * length(r[j].d));
            }
        }
        first = end;
    }
    if (COUNT_TESTS && first < SPP) g_truncated = true;
    return blocked;
}
#endif

// The denoiser's inputs of a pixel (HVK_SHADOW_AUX): blocked count, rays, the half-set variance
// (none for a skip's answer or a stopped pixel, whose first round agreed), nearest blocker.
void write_aux(ivec2 ip, float blocked, bool hit, bool answered, bool stopped, Aux aux) {
#ifdef HVK_SHADOW_AUX
    float rays = float(stopped ? ADAPTIVE : SPP);
    float variance = answered || stopped ? 0.0 : half_set_variance(blocked, aux.blocked_a, aux.n_a, rays);
    imageStore(shadow_aux, ip, vec4(blocked, hit ? rays : 0.0, variance, aux.nearest < NO_BLOCKER ? aux.nearest : -1.0));
#endif
}

// Counting variant: the HVK_COUNT_* bits (hvk_constants.h) flag a pixel whose loops were cut
// short (see ranges.glsl), one a skip (horizon or certainly lit) answered without rays, one
// adaptive sampling stopped after ADAPTIVE rays; the low bits count triangle tests. Words 1-3:
// the pixel's bundle, its rays' bounding-volume tests, the box-shaft tests of the walk it leads
// and that walk's record.
void write_counts(uvec2 px, uint tests, bool answered, bool stopped, uint bundle, uint shaft_tests, uint walk) {
    uint i = px.y * frame.dims.x + px.x, plane = frame.dims.x * frame.dims.y;
    test_count[i] = min(tests, HVK_COUNT_TESTS_MASK) | (g_truncated ? HVK_COUNT_TRUNCATED_BIT : 0u) |
                    (answered ? HVK_COUNT_ANSWERED_BIT : 0u) | (stopped ? HVK_COUNT_STOPPED_BIT : 0u);
    test_count[plane + i] = bundle;
    test_count[2u * plane + i] = g_box_tests;
    test_count[3u * plane + i] = shaft_tests;
    test_count[4u * plane + i] = walk;
    test_count[5u * plane + i] = g_walk_box_tests;
    test_count[6u * plane + i] = g_walk_slots;
}

#ifdef HVK_ACCEL_BUNDLES
// Bundle traversal: each invocation shades BUNDLE_ROWS pixels of one column, so a subgroup's
// bundle is its lanes' columns, BUNDLE_ROWS tall. The casting pixels' origins bound the shaft;
// one walk lists its leaves (bundle.glsl); then every pixel casts its rays against the list, or
// walks the tree per ray if the list overflowed. Every lane reaches the walk (uniform control
// flow), with or without rays.
void bundle_main() {
    uvec2 first;
    if (!strided_tile(gl_WorkGroupSize.xy * uvec2(1u, BUNDLE_ROWS), first)) return;  // the whole workgroup
    uvec2 column = first + gl_LocalInvocationID.xy * uvec2(1u, BUNDLE_ROWS);
    uint casting = 0u, behind = 0u, lit = 0u;  // bit k: pixel k of the column
    vec3 lo = vec3(3.0e38), hi = vec3(-3.0e38);
    Surface rows[BUNDLE_ROWS];  // the G-buffer read once a pixel: its loads led the step-1 JIT profile
    for (uint k = 0u; k < BUNDLE_ROWS; ++k) {
        uvec2 px = column + uvec2(0u, k);
        bool inside = px.x < frame.dims.x && px.y < frame.dims.y;
        Surface q = surface_at(ivec2(min(px, frame.dims.xy - 1u)));
        rows[k] = q;
        uint kind = pixel_kind(inside, q);
        if (kind == PIXEL_CASTS) {
            casting |= 1u << k;
            lo = min(lo, q.o);
            hi = max(hi, q.o);
        }
        if (kind == PIXEL_BEHIND) behind |= 1u << k;
        if (kind == PIXEL_LIT) lit |= 1u << k;
    }
    // One walk for the bundle; if its leaves overflow, each ray walks the tree itself. (Measured:
    // walking each row of an overflowed bundle again cost more than it saved, 0.73x against
    // 0.65x the per-ray pass at step 5 and 1.30x against 1.02x at step 10, 640x480 spp 3.)
    bool listed = false, walk_truncated = false;
    uint walk = 0u, shaft_tests = 0u;  // counting: the record of the walk this lane leads
    if (bundle_any(casting != 0u)) {
        listed = bundle_collect(make_shaft(lo, hi));
        walk_truncated = g_truncated;
        if (COUNT_TESTS && casting != 0u && subgroupElect()) {
            walk = HVK_COUNT_WALK_BIT | (listed ? 0u : HVK_COUNT_WALK_OVERFLOW_BIT) |
                   min(bundle_count, HVK_COUNT_WALK_CANDIDATES_MASK);
            shaft_tests = g_shaft_tests;
        }
    }
    for (uint k = 0u; k < BUNDLE_ROWS; ++k) {
        uvec2 px = column + uvec2(0u, k);
        bool inside = px.x < frame.dims.x && px.y < frame.dims.y;
        ivec2 ip = ivec2(min(px, frame.dims.xy - 1u));
        bool casts = (casting & (1u << k)) != 0u;
        g_truncated = walk_truncated;
        g_box_tests = 0u;
        g_walk_box_tests = 0u;
        g_walk_slots = 0u;
        uint tests = 0u;
        bool stopped = false;
        float blocked = (behind & (1u << k)) != 0u ? float(SPP) : 0.0;
        Aux aux = Aux(0.0, 0.0, 3.0e38);
        Surface q = rows[k];
        // every lane, with rays or not: the bundle's loops are the subgroup's
        if (bundle_any(casts)) blocked += cast_rays_bundled(px, q, casts, listed, tests, stopped, aux);
        if (!inside) continue;
        bool answered = ((behind | lit) & (1u << k)) != 0u;
        write_aux(ip, blocked, q.hit, answered, stopped, aux);
        imageStore(shadow_factor, ip, vec4(blocked / float(stopped ? ADAPTIVE : SPP)));
        if (COUNT_TESTS) {
            bool leads = k == findLSB(casting);
            uint bundle = casts ? HVK_COUNT_BUNDLE_MEMBER_BIT | (listed ? 0u : HVK_COUNT_BUNDLE_FALLBACK_BIT) : 0u;
            write_counts(px, tests, ((behind | lit) & (1u << k)) != 0u, stopped, bundle, leads ? shaft_tests : 0u,
                         leads ? walk : 0u);
        }
    }
}
#endif

void main() {
#ifdef HVK_ACCEL_BUNDLES
    if (BUNDLES) {
        bundle_main();
        return;
    }
#endif
    const uint lanes = SAMPLE_LANES ? SPP : 1u;
    uint lane = SAMPLE_LANES ? gl_LocalInvocationID.x % SPP : 0u;
    uvec2 first;
    if (!strided_tile(uvec2(gl_WorkGroupSize.x / lanes, gl_WorkGroupSize.y), first)) return;  // the whole workgroup
    uvec2 px = first + gl_LocalInvocationID.xy / uvec2(lanes, 1u);
    bool inside = px.x < frame.dims.x && px.y < frame.dims.y;
    if (!SAMPLE_LANES && !inside) return;  // with lanes, every invocation must reach the barrier
    ivec2 ip = ivec2(min(px, frame.dims.xy - 1u));
    Surface q = surface_at(ip);
    uint kind = pixel_kind(inside, q);
    uint tests = 0u;
    bool stopped = false;
    Aux aux = Aux(0.0, 0.0, 3.0e38);
    float blocked = kind == PIXEL_BEHIND ? float(SPP / lanes) : 0.0;
    if (kind == PIXEL_CASTS) blocked = cast_rays(px, q, lane, lane + SPP / lanes, tests, stopped, aux);
    bool answered = kind == PIXEL_BEHIND || kind == PIXEL_LIT;  // by a skip, without rays
    if (SAMPLE_LANES) {
        uint i = gl_LocalInvocationIndex;
        lane_blocked[i] = uint(blocked) | (g_truncated ? 0x80000000u : 0u);
        lane_tests[i] = tests;
        if (COUNT_TESTS) lane_box_tests[i] = uvec3(g_box_tests, g_walk_box_tests, g_walk_slots);
#ifdef HVK_SHADOW_AUX
        lane_nearest[i] = aux.nearest;
#endif
        barrier();
        if (lane != 0u || !inside) return;
        blocked = 0.0;
        tests = 0u;
        aux = Aux(0.0, 0.0, 3.0e38);
        for (uint k = i; k < i + SPP; ++k) {
            blocked += float(lane_blocked[k] & 0x7fffffffu);
            g_truncated = g_truncated || (lane_blocked[k] & 0x80000000u) != 0u;
            tests += lane_tests[k];
            if (COUNT_TESTS && k > i) {  // the pixel's other lanes' slab tests and walks (lane 0's are its own)
                g_box_tests += lane_box_tests[k].x;
                g_walk_box_tests += lane_box_tests[k].y;
                g_walk_slots += lane_box_tests[k].z;
            }
#ifdef HVK_SHADOW_AUX
            // lane k - i cast sample k - i (none where a skip answered the pixel)
            bool first_half = in_first_half(k - i);
            aux.blocked_a += first_half ? float(lane_blocked[k] & 0x7fffffffu) : 0.0;
            aux.n_a += first_half && !answered ? 1.0 : 0.0;
            aux.nearest = min(aux.nearest, lane_nearest[k]);
#endif
        }
    }
    write_aux(ip, blocked, q.hit, answered, stopped, aux);
    blocked /= float(stopped ? ADAPTIVE : SPP);
    imageStore(shadow_factor, ip, vec4(blocked));
    if (COUNT_TESTS) write_counts(px, tests, answered, stopped, 0u, 0u, 0u);
}
