#ifndef HVK_TRACE_GLSL
#define HVK_TRACE_GLSL
// One traversal serves both query kinds: ANY_HIT stops at the first blocker (shadow rays),
// otherwise it keeps the closest hit (primary rays). ACCEL and COUNT_TESTS are specialization
// constants of the including pass, so each pipeline compiles only the loop it uses.
#define ACCEL_NONE 0u
#define ACCEL_SPHERES 1u

// Returns true on a hit; `tmax` shrinks to the hit distance, `hit_tri` names the triangle.
bool trace(vec3 o, vec3 d, bool any_hit, inout float tmax, out uint hit_tri, inout uint tests) {
    bool found = false;
    hit_tri = 0xffffffffu;
    float t;
    if (ACCEL == ACCEL_NONE) {
        uint n = frame.dims.w;
        for (uint i = 0u; i < n; ++i) {
            if (COUNT_TESTS) tests++;
            if (hit_triangle(o, d, i, tmax, t)) {
                found = true; tmax = t; hit_tri = i;
                if (any_hit) return true;
            }
        }
    } else {
        uint n_obj = frame.counts.x;
        for (uint j = 0u; j < n_obj; ++j) {
            if (!hit_sphere(o, d, objects[j].sphere, tmax)) continue;
            uint first = objects[j].range.x, end = first + objects[j].range.y;
            for (uint i = first; i < end; ++i) {
                if (COUNT_TESTS) tests++;
                if (hit_triangle(o, d, i, tmax, t)) {
                    found = true; tmax = t; hit_tri = i;
                    if (any_hit) return true;
                }
            }
        }
    }
    return found;
}
#endif
