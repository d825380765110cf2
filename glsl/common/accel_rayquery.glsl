#ifndef HVK_ACCEL_RAYQUERY_GLSL
#define HVK_ACCEL_RAYQUERY_GLSL
// --accel rayquery: the driver's acceleration structure (native/accel_structure.cpp) through
// GL_EXT_ray_query, the way hybrid renderers trace shadows on GPUs with ray tracing. The driver's
// triangle test is not ours (lavapipe's: watertight, Woop et al.); the enclosure's triangles are
// outside the structure, as for our BVH, and are tested here with ours when not skipped, so the
// same enclosure rule applies. Segments are the same as every mode's: o + t d, t in [0, tmax].
// See accel.glsl for the two functions. The including pass enables GL_EXT_ray_query first thing.
#include "frame.glsl"
#include "ranges.glsl"
#include "cone.glsl"

layout(set = 0, binding = HVK_BINDING_TLAS) uniform accelerationStructureEXT tlas;

const bool ACCEL_HAS_BOUNDS = false;  // nothing to test a cone against: the host refuses the lit skip

bool trace(vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax, out uint hit_tri, inout uint tests) {
    bool found = false;
    hit_tri = NO_TRIANGLE;
    Ray r = make_ray(o, d);
    if (test_enclosure(r, skip_enclosure, any_hit, tmax, hit_tri, found, tests)) return true;
    if (frame.dims.w == frame.counts.z) return found;  // nothing but the enclosure: no structure
    // Opaque geometry: the driver confirms every candidate itself, so one proceed call finishes
    // the query; a shadow ray stops at the first blocker it finds.
    rayQueryEXT q;
    uint flags = gl_RayFlagsOpaqueEXT | (any_hit ? gl_RayFlagsTerminateOnFirstHitEXT : 0u);
    rayQueryInitializeEXT(q, tlas, flags, 0xffu, o, 0.0, d, tmax);
    while (rayQueryProceedEXT(q)) {
    }
    if (rayQueryGetIntersectionTypeEXT(q, true) == gl_RayQueryCommittedIntersectionTriangleEXT) {
        tmax = rayQueryGetIntersectionTEXT(q, true);
        // the structure's triangles follow the enclosure's in the ids (frame.counts.z of them)
        hit_tri = frame.counts.z + uint(rayQueryGetIntersectionPrimitiveIndexEXT(q, true));
        return true;
    }
    return found;
}

bool geometry_misses_cone(LightCone k) { return false; }
#endif
