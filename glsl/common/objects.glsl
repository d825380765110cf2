#ifndef HVK_OBJECTS_GLSL
#define HVK_OBJECTS_GLSL
// The scene's objects, for the modes that bound each by its sphere (accel_spheres.glsl,
// accel_grid.glsl).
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

// True when no object's triangles can meet the cone: every object's sphere, then its triangles.
// The enclosure is object 0, skipped when frame.counts.y says so (as shadow rays skip it).
bool objects_miss_cone(LightCone k) {
    uint j;
    for (j = frame.counts.y > 0u ? 1u : 0u; j < frame.counts.x; ++j)
        if (sphere_meets_cone(objects[j].sphere.xyz, objects[j].sphere.w, k) &&
            range_meets_cone(objects[j].range.x, objects[j].range.y, k))
            return false;
    return j >= frame.counts.x;  // a loop cut by the loop cap proves nothing
}
#endif
