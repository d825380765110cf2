// One binding table shared by every pass (set 0). Mirrored by native/layouts.hpp; any change here
// must change there too (static_asserts check sizes, the binding numbers are listed in both).
#ifndef HVK_BINDINGS_GLSL
#define HVK_BINDINGS_GLSL

// std140 == std430 here: every member is a 16-byte vec4/uvec4 or a mat4.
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
                        // z enclosure triangles (the first z triangles; BVH mode tests them apart)
    vec4 ray;           // shadow-ray origin (origin.glsl): x fixed offset along the normal (world
                        // units); ulp rule: y absolute offset below |coordinate| z
};

// Shadow-ray triangle record, 48 bytes: the ray test needs nothing but these. With --accel bvh
// the same binding holds them in BVH leaf order (the enclosure's triangles first, in place).
//   [0] v0.xyz, w unused   [1] v1.xyz   [2] v2.xyz
// The corners themselves, not v0 + edges: the watertight test needs every shared corner to be
// the same float in each triangle around it, and v0 + (v1 - v0) is not v1 in float32. Moller-
// Trumbore forms e1 = v1 - v0, e2 = v2 - v0 per test, the float32 subtractions the host made
// before, so its results are unchanged (cost: native/layouts.hpp ShadowTriangle).
// Object record, 32 bytes: [0] bounding sphere (xyz centre, w radius), [1] x first triangle, y count.
struct Object {
    vec4 sphere;
    uvec4 range;
};

layout(set = 0, binding = 0, std140) uniform Frame { FrameParams frame; };
layout(set = 0, binding = 3, std430) readonly buffer Triangles { vec4 tri[]; };
layout(set = 0, binding = 4, std430) readonly buffer Objects { Object objects[]; };
layout(set = 0, binding = 6, std430) buffer TestCounts { uint test_count[]; };
// Per-triangle shading record (primary-ray pass only): [0] geometric normal, [1] albedo.
layout(set = 0, binding = 7, std430) readonly buffer TriShading { vec4 tri_shading[]; };
layout(set = 0, binding = 11, std430) readonly buffer BvhNodes { vec4 bvh[]; };  // BvhNode, see bvh.glsl
layout(set = 0, binding = 12, std430) readonly buffer BvhIds { uint bvh_ids[]; };
layout(set = 0, binding = 13) uniform samplerBuffer bvh_texels;  // the same nodes, 4 RGBA32F texels each
layout(set = 0, binding = 14) uniform samplerBuffer tri_texels;  // the same triangles, 3 RGBA32F texels each

#endif
