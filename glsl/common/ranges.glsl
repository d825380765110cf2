#ifndef HVK_RANGES_GLSL
#define HVK_RANGES_GLSL
// A run of consecutive triangles against one ray: the leaf of every accel mode.
#include "frame.glsl"
#include "intersect.glsl"

// lavapipe before Mesa 24 (gallivm) ends every loop of an invocation once all loops together have
// run 65535 iterations, silently. The counting variant records whether a loop stopped early, so
// a benchmark can never report a truncated (wrong) shadow as a result.
bool g_truncated = false;
// The counting variant's bounding-volume tests of the rays: BVH slab tests, or object spheres.
uint g_box_tests = 0u;
// The counting variant's record of the per-ray walks' SIMD use (shadow.comp count_walk): the slab
// tests of this invocation's own walks, and for each walk its subgroup ran, the lane-slots it
// took (the subgroup's size times its most slab tests in any lane: a vector steps until its
// slowest lane is done), added by one lane of the subgroup.
uint g_walk_box_tests = 0u;
uint g_walk_slots = 0u;

const uint NO_TRIANGLE = 0xffffffffu;  // a hit_tri that names no triangle: nothing hit yet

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

// The enclosure's triangles (the first frame.counts.z), which a structure leaves out (their few
// large faces would only bloat its bounds), tested apart; with skip_enclosure the first
// frame.counts.y of them are not tested (the enclosure skip). Returns test_range's answer.
bool test_enclosure(Ray r, bool skip_enclosure, bool any_hit, inout float tmax, inout uint hit_tri, inout bool found,
                    inout uint tests) {
    uint skipped = skip_enclosure ? frame.counts.y : 0u;
    return test_range(r, skipped, frame.counts.z - min(skipped, frame.counts.z), any_hit, tmax, hit_tri, found, tests);
}
#endif
