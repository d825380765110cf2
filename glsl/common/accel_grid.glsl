#ifndef HVK_ACCEL_GRID_GLSL
#define HVK_ACCEL_GRID_GLSL
// --accel grid: a uniform grid of the objects' bounding spheres (native/grid.hpp), walked cell by
// cell with a 3-D DDA (Amanatides & Woo 1987), the enclosure's triangles tested apart as with the
// BVH (see accel.glsl). Each cell lists the objects whose sphere's box meets it (grown by 1e-3 of
// a cell): every listed sphere is tested as in --accel spheres, then its triangle run.
#include "frame.glsl"
#include "ranges.glsl"
#include "cone.glsl"
#include "objects.glsl"  // the certainly-lit skip's cone test


// The grid's records as RGBA32F texels, two a record (native/grid.hpp HostGrid): a record per cell
// (first reference, count), then the references (sphere; first triangle, count). Texels: on
// lavapipe a storage read whose address differs per lane is a scalar loop, a texel fetch is not
// (native/layouts.hpp BvhNode). Where the cells lie comes with the frame's parameters.
layout(set = 0, binding = HVK_BINDING_GRID_TEXELS) uniform textureBuffer grid_texels;
vec4 grid_sphere(uint i) { return texelFetch(grid_texels, int(2u * i)); }
uvec2 grid_range(uint i) { return floatBitsToUint(texelFetch(grid_texels, int(2u * i + 1u)).xy); }

const bool ACCEL_HAS_BOUNDS = true;
// The receiver skip (shadow.comp receiver_clear): the next trace() leaves out the object of this
// sphere, NO_SPHERE for none. The host lists it only where no two objects' spheres are the same
// (frame.grid_dims.w), so a sphere names one object, and a reference's sphere is its record's.
#define HVK_ACCEL_RECEIVER_SKIP
const vec4 NO_SPHERE = vec4(0.0, 0.0, 0.0, -1.0);  // no sphere has radius -1
vec4 g_receiver_sphere = NO_SPHERE;
vec4 receiver_sphere(uint object) {
    return object > 0u && frame.grid_dims.w != 0u ? objects[object - 1u].sphere : NO_SPHERE;
}

bool trace(vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax, out uint hit_tri, inout uint tests) {
    bool found = false;
    hit_tri = NO_TRIANGLE;
    Ray r = make_ray(o, d);
    if (test_enclosure(r, skip_enclosure, any_hit, tmax, hit_tri, found, tests)) return true;

    vec3 lo = frame.grid_lo.xyz;
    ivec3 dims = ivec3(frame.grid_dims.xyz);
    vec3 cs = frame.grid_cell.xyz;
    vec3 hi = lo + vec3(dims) * cs;
    // An axis the ray all but parallels does not move: no step along it, its slabs at +-infinity.
    bvec3 moves = greaterThanEqual(abs(d), vec3(1e-30));
    vec3 inv = mix(vec3(1e30), 1.0 / d, moves);
    vec3 t0 = (lo - o) * inv, t1 = (hi - o) * inv;
    vec3 tlo = min(t0, t1), thi = max(t0, t1);
    float tn = max(max(max(tlo.x, tlo.y), tlo.z), 0.0);
    float tf = min(min(thi.x, thi.y), thi.z);
    if (!(tn <= min(tf, tmax))) return found;
    ivec3 c = clamp(ivec3(floor((o + d * tn - lo) / cs)), ivec3(0), dims - 1);
    ivec3 stp = mix(ivec3(0), ivec3(sign(d)), moves);
    vec3 tnext = mix(vec3(3.0e38), (lo + (vec3(c) + vec3(greaterThan(stp, ivec3(0)))) * cs - o) * inv, moves);
    vec3 tdelta = cs * abs(inv);
    bool walked = false;  // the walk ended by its own test, not by a loop cap (ranges.glsl)
    for (;;) {
        uvec2 cell = grid_range(uint(c.x + dims.x * (c.y + dims.y * c.z)));
        uint i;
        for (i = cell.x; i < cell.x + cell.y; ++i) {
            vec4 sphere = grid_sphere(i);
            if (sphere == g_receiver_sphere) continue;  // the receiver skip
            if (COUNT_TESTS) g_box_tests++;
            if (!hit_sphere(o, d, sphere, tmax)) continue;
            uvec2 tri = grid_range(i);
            if (test_range(r, tri.x, tri.y, any_hit, tmax, hit_tri, found, tests)) return true;
        }
        if (COUNT_TESTS && i < cell.x + cell.y) g_truncated = true;
        float texit = min(min(tnext.x, tnext.y), tnext.z);
        // A hit within this cell is nearer than anything a later cell lists (an object met past
        // the face within the slack is listed here too); the segment may end here as well.
        if (texit >= min(tf, tmax)) { walked = true; break; }
        if (tnext.x == texit) { c.x += stp.x; tnext.x += tdelta.x; }
        else if (tnext.y == texit) { c.y += stp.y; tnext.y += tdelta.y; }
        else { c.z += stp.z; tnext.z += tdelta.z; }
        if (any(lessThan(c, ivec3(0))) || any(greaterThanEqual(c, dims))) { walked = true; break; }
    }
    if (COUNT_TESTS && !walked) g_truncated = true;
    return found;
}

// As --accel spheres (the grid's order permutes each object's run in place, so a run names the
// same triangles).
bool geometry_misses_cone(LightCone k) { return objects_miss_cone(k); }
#endif
