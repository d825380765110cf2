#ifndef HVK_TRACE_GLSL
#define HVK_TRACE_GLSL
// One traversal serves both query kinds: ANY_HIT stops at the first blocker (shadow rays),
// otherwise it keeps the closest hit (primary rays). ACCEL and COUNT_TESTS are specialization
// constants of the including pass, so each pipeline compiles only the loop it uses.
#define ACCEL_NONE 0u
#define ACCEL_SPHERES 1u
#define ACCEL_BVH 2u
// lavapipe (gallivm) ends every loop of an invocation once all loops together have run 65535
// iterations, silently. The counting variant records whether a loop stopped early, so a
// benchmark can never report a truncated (wrong) shadow as a result.
bool g_truncated = false;

// Tests the `count` triangles from `first`; returns true when an any-hit query may stop.
bool test_range(Ray r, uint first, uint count, bool any_hit, inout float tmax, inout uint hit_tri,
                inout bool found, inout uint tests) {
    float t;
    uint i;
    for (i = first; i < first + count; ++i) {
        if (COUNT_TESTS) tests++;
        if (hit_triangle(r, i, tmax, t)) {
            found = true; tmax = t; hit_tri = i;
            if (any_hit) return true;
        }
    }
    if (COUNT_TESTS && i < first + count) g_truncated = true;
    return false;
}

#include "bvh.glsl"

// Returns true on a hit; `tmax` shrinks to the hit distance, `hit_tri` names the triangle.
// `skip_enclosure`: leave out the scene's convex enclosure (frame.counts.y triangles, 0 when the
// host could not prove the skip exact). A segment whose two ends are strictly inside a convex
// enclosure cannot cross its faces, so for shadow rays those tests can never change the answer.
bool trace(vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax, out uint hit_tri, inout uint tests) {
    bool found = false;
    hit_tri = 0xffffffffu;
    Ray r = make_ray(o, d);
    uint skipped = skip_enclosure ? frame.counts.y : 0u;
    if (ACCEL == ACCEL_BVH) {
        // The BVH holds everything but the enclosure, whose few large faces would only bloat its
        // boxes; they are tested here, when they are not skipped.
        if (test_range(r, skipped, frame.counts.z - min(skipped, frame.counts.z), any_hit, tmax, hit_tri, found, tests))
            return true;
        return trace_bvh(r, any_hit, tmax, hit_tri, tests) || found;
    }
    if (ACCEL == ACCEL_NONE) {
        if (test_range(r, skipped, frame.dims.w - skipped, any_hit, tmax, hit_tri, found, tests)) return true;
    } else {
        uint n_obj = frame.counts.x;
        uint j;
        for (j = skipped > 0u ? 1u : 0u; j < n_obj; ++j) {  // the enclosure is object 0
            if (!hit_sphere(o, d, objects[j].sphere, tmax)) continue;
            if (test_range(r, objects[j].range.x, objects[j].range.y, any_hit, tmax, hit_tri, found, tests))
                return true;
        }
        if (COUNT_TESTS && j < n_obj) g_truncated = true;
    }
    return found;
}
#endif
