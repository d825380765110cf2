#ifndef HVK_ACCEL_SPHERES_GLSL
#define HVK_ACCEL_SPHERES_GLSL
// --accel spheres: each object's bounding sphere before its triangles, the thesis's Listing 7
// cull (see accel.glsl).
#include "frame.glsl"
#include "ranges.glsl"
#include "cone.glsl"
#include "objects.glsl"


const bool ACCEL_HAS_BOUNDS = true;

bool trace(vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax, out uint hit_tri, inout uint tests) {
    bool found = false;
    hit_tri = NO_TRIANGLE;
    Ray r = make_ray(o, d);
    uint skipped = skip_enclosure ? frame.counts.y : 0u;
    uint n_obj = frame.counts.x;
    uint j;
    for (j = skipped > 0u ? 1u : 0u; j < n_obj; ++j) {  // the enclosure is object 0
        if (COUNT_TESTS) g_box_tests++;
        if (!hit_sphere(o, d, objects[j].sphere, tmax)) continue;
        if (test_range(r, objects[j].range.x, objects[j].range.y, any_hit, tmax, hit_tri, found, tests))
            return true;
    }
    if (COUNT_TESTS && j < n_obj) g_truncated = true;
    return found;
}

bool geometry_misses_cone(LightCone k) { return objects_miss_cone(k); }
#endif
