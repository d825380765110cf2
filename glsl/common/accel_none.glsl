#ifndef HVK_ACCEL_NONE_GLSL
#define HVK_ACCEL_NONE_GLSL
// --accel none: every triangle, as the thesis's unoptimized run (see accel.glsl).
#include "frame.glsl"
#include "ranges.glsl"
#include "cone.glsl"

const bool ACCEL_HAS_BOUNDS = false;  // the host refuses the certainly-lit skip here

bool trace(vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax, out uint hit_tri, inout uint tests) {
    bool found = false;
    hit_tri = NO_TRIANGLE;
    Ray r = make_ray(o, d);
    uint skipped = skip_enclosure ? frame.counts.y : 0u;
    if (test_range(r, skipped, frame.dims.w - skipped, any_hit, tmax, hit_tri, found, tests)) return true;
    return found;
}

bool geometry_misses_cone(LightCone k) { return false; }
#endif
