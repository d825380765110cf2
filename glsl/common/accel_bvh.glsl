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

// The enclosure's triangles, tested apart from the tree (its few large faces would only bloat
// the boxes) when they are not skipped: true when one ends an any-hit ray.
bool trace_enclosure(Ray r, bool any_hit, bool skip_enclosure, inout float tmax, inout uint hit_tri, inout bool found,
                     inout uint tests) {
    uint skipped = skip_enclosure ? frame.counts.y : 0u;
    return test_range(r, skipped, frame.counts.z - min(skipped, frame.counts.z), any_hit, tmax, hit_tri, found, tests);
}

bool trace(vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax, out uint hit_tri, inout uint tests) {
    bool found = false;
    hit_tri = NO_TRIANGLE;
    Ray r = make_ray(o, d);
    if (trace_enclosure(r, any_hit, skip_enclosure, tmax, hit_tri, found, tests)) return true;
    return trace_bvh(r, 0u, frame.counts.w, any_hit, tmax, hit_tri, tests) || found;
}

// trace() with the tree walked from node `start`, or through the threaded subtrees `entries`
// (see trace_bvh_list): an overflowed bundle's rays (bundle.glsl).
bool trace_from(uint start, ThreadList entries, vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax,
                out uint hit_tri, inout uint tests) {
    bool found = false;
    hit_tri = NO_TRIANGLE;
    Ray r = make_ray(o, d);
    if (trace_enclosure(r, any_hit, skip_enclosure, tmax, hit_tri, found, tests)) return true;
    return trace_bvh_list(r, start, entries, any_hit, tmax, hit_tri, tests) || found;
}

bool geometry_misses_cone(LightCone k) {
    // The enclosure is tested apart from the tree: only when all of it is skipped.
    if (frame.counts.y != frame.counts.z) return false;
    return bvh_misses_cone(k);
}
#endif
