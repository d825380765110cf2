#ifndef HVK_ACCEL_BVH_GLSL
#define HVK_ACCEL_BVH_GLSL
// --accel bvh: our BVH (bvh.glsl), with the enclosure's triangles outside it (see accel.glsl).
#include "frame.glsl"
#include "ranges.glsl"
#include "cone.glsl"
#include "bvh.glsl"
#include "bundle.glsl"
#define HVK_ACCEL_BUNDLES  // bundle traversal (bundle.glsl) is available

const bool ACCEL_HAS_BOUNDS = true;

// trace() (accel.glsl) with the tree walked from node `start`, entry `thread_start` (see trace_bvh).
bool trace_from(uint start, uint thread_start, vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax, out uint hit_tri,
                inout uint tests) {
    bool found = false;
    hit_tri = NO_TRIANGLE;
    Ray r = make_ray(o, d);
    // The BVH holds everything but the enclosure (ranges.glsl test_enclosure).
    if (test_enclosure(r, skip_enclosure, any_hit, tmax, hit_tri, found, tests)) return true;
    return trace_bvh(r, start, thread_start, any_hit, tmax, hit_tri, tests) || found;
}

bool trace(vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax, out uint hit_tri, inout uint tests) {
    return trace_from(0u, frame.counts.w, o, d, any_hit, skip_enclosure, tmax, hit_tri, tests);
}

bool geometry_misses_cone(LightCone k) {
    // The enclosure is tested apart from the tree: only when all of it is skipped.
    if (frame.counts.y != frame.counts.z) return false;
    return bvh_misses_cone(k);
}
#endif
