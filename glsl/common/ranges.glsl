#ifndef HVK_RANGES_GLSL
#define HVK_RANGES_GLSL
// A run of consecutive triangles against one ray: the leaf of every accel mode.
#include "intersect.glsl"

// lavapipe before Mesa 24 (gallivm) ends every loop of an invocation once all loops together have
// run 65535 iterations, silently. The counting variant records whether a loop stopped early, so
// a benchmark can never report a truncated (wrong) shadow as a result.
bool g_truncated = false;
// The counting variant's bounding-volume tests of the rays: BVH slab tests, or object spheres.
uint g_box_tests = 0u;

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
#endif
