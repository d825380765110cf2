#ifndef HVK_FRAME_GLSL
#define HVK_FRAME_GLSL
// The frame's parameters, read by every pass. Mirrored by native/layouts.hpp FrameParams, whose
// static_asserts check the offsets. std140 == std430 here: every member is a vec4/uvec4 or a mat4.
#include "hvk_constants.h"

struct FrameParams {
    mat4 view_proj;     // world -> Vulkan clip space (y down, z in [0,1])
    vec4 eye;           // xyz camera position
    vec4 cam_right;     // xyz: right * tan(fov_y/2) * aspect
    vec4 cam_up;        // xyz: up * tan(fov_y/2)
    vec4 cam_forward;   // xyz: unit view direction
    vec4 light;         // xyz centre, w radius of the spherical light
    vec4 shading;       // x ambient, y diffuse, z specular weight, w shininess
    uvec4 dims;         // x width, y height, z seed, w triangle count
    uvec4 counts;       // x object count, y enclosure triangles skipped by shadow rays (0: none),
                        // z enclosure triangles (the first z triangles; BVH mode tests them apart),
                        // w the BVH's threaded root entry: its texel (native/layouts.hpp BvhThreadEntry)
    vec4 ray;           // shadow-ray origin (origin.glsl): x fixed offset along the normal (world
                        // units); ulp rule: y absolute offset below |coordinate| z
    vec4 map;           // shadow map (native/shadow_map.hpp; 0 with rays): x 1 / far (the map stores
                        // distance from the light's centre times x), y texels along a face, z the
                        // nearest distance any map geometry has from the centre, w the lookup's
                        // normal offset in texel footprints
    vec4 grid_lo;       // --accel grid (0 otherwise; native/grid.hpp GridFrame): xyz lower corner
    vec4 grid_cell;     // xyz a cell's size
    uvec4 grid_dims;    // xyz cells along each axis, w 1 where no two objects' spheres are equal
};

layout(set = 0, binding = HVK_BINDING_FRAME, std140) uniform Frame { FrameParams frame; };
#endif
