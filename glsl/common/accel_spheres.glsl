#ifndef HVK_ACCEL_SPHERES_GLSL
#define HVK_ACCEL_SPHERES_GLSL
// --accel spheres: each object's bounding sphere before its triangles, the thesis's Listing 7
// cull (see accel.glsl).
#include "frame.glsl"
#include "ranges.glsl"
#include "cone.glsl"

// Object record, 32 bytes (native/layouts.hpp Object): [0] bounding sphere (xyz centre, w radius),
// [1] x first triangle, y count. Object 0 is the enclosure when there is one.
struct Object {
    vec4 sphere;
    uvec4 range;
};
layout(set = 0, binding = HVK_BINDING_OBJECTS, std430) readonly buffer Objects { Object objects[]; };

const bool ACCEL_HAS_BOUNDS = true;
// PROBE: the records again as texels, two a record (sphere, then range as bits).
layout(set = 0, binding = HVK_BINDING_BVH_TEXELS) uniform textureBuffer object_texels;
vec4 record_sphere(uint i) { return texelFetch(object_texels, int(2u * i)); }
uvec4 record_range(uint i) { return floatBitsToUint(texelFetch(object_texels, int(2u * i + 1u))); }

bool trace_loop(vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax, out uint hit_tri, inout uint tests);

// PROBE: any-hit rays walk the uniform grid (native/scene.cpp probe_grid_records) cell by cell.
bool trace(vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax, out uint hit_tri, inout uint tests) {
    if (!any_hit) return trace_loop(o, d, any_hit, skip_enclosure, tmax, hit_tri, tests);
    bool found = false;
    hit_tri = NO_TRIANGLE;
    Ray r = make_ray(o, d);
    uint skipped = skip_enclosure ? frame.counts.y : 0u;
    if (skipped == 0u) {
        if (COUNT_TESTS) g_box_tests++;
        if (hit_sphere(o, d, objects[0].sphere, tmax) &&
            test_range(r, objects[0].range.x, objects[0].range.y, any_hit, tmax, hit_tri, found, tests))
            return true;
    }
    uint head = frame.counts.x;
    vec3 lo = objects[head].sphere.xyz;
    ivec3 dims = ivec3(objects[head].range.xyz);
    uint cell_base = objects[head].range.w;
    vec3 cs = objects[head + 1u].sphere.xyz;
    vec3 hi = lo + vec3(dims) * cs;
    vec3 inv = 1.0 / mix(d, vec3(1e-30), lessThan(abs(d), vec3(1e-30)));
    vec3 t0 = (lo - o) * inv, t1 = (hi - o) * inv;
    vec3 tlo = min(t0, t1), thi = max(t0, t1);
    float tn = max(max(max(tlo.x, tlo.y), tlo.z), 0.0);
    float tf = min(min(min(thi.x, thi.y), thi.z), tmax);
    if (!(tn <= tf)) return found;
    ivec3 c = clamp(ivec3(floor((o + d * tn - lo) / cs)), ivec3(0), dims - 1);
    ivec3 stp = ivec3(greaterThan(d, vec3(0.0))) - ivec3(lessThan(d, vec3(0.0)));
    vec3 tnext = (lo + (vec3(c) + vec3(greaterThan(d, vec3(0.0)))) * cs - o) * inv;
    tnext = mix(tnext, vec3(3.0e38), equal(stp, ivec3(0)));
    vec3 tdelta = cs * abs(inv);
    for (;;) {
        uvec2 rg = record_range(cell_base + uint(c.x + dims.x * (c.y + dims.y * c.z))).xy;
        for (uint i = rg.x; i < rg.x + rg.y; ++i) {
            if (COUNT_TESTS) g_box_tests++;
            if (!hit_sphere(o, d, record_sphere(i), tmax)) continue;
            uvec2 tr = record_range(i).xy;
            if (test_range(r, tr.x, tr.y, any_hit, tmax, hit_tri, found, tests)) return true;
        }
        float texit = min(min(tnext.x, tnext.y), tnext.z);
        if (texit >= tf) break;
        if (tnext.x == texit) { c.x += stp.x; tnext.x += tdelta.x; }
        else if (tnext.y == texit) { c.y += stp.y; tnext.y += tdelta.y; }
        else { c.z += stp.z; tnext.z += tdelta.z; }
        if (any(lessThan(c, ivec3(0))) || any(greaterThanEqual(c, dims))) break;
    }
    return found;
}

bool trace_loop(vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax, out uint hit_tri, inout uint tests) {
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

bool geometry_misses_cone(LightCone k) {
    // the enclosure is object 0, skipped when frame.counts.y says so (as in trace)
    uint j;
    for (j = frame.counts.y > 0u ? 1u : 0u; j < frame.counts.x; ++j)
        if (sphere_meets_cone(objects[j].sphere.xyz, objects[j].sphere.w, k) &&
            range_meets_cone(objects[j].range.x, objects[j].range.y, k))
            return false;
    return j >= frame.counts.x;  // a loop cut by the loop cap proves nothing
}
#endif
