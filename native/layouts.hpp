// Host mirrors of the GPU data layouts in glsl/common/bindings.glsl. Sizes and offsets are
// checked here so a change on one side without the other fails to compile.
#pragma once
#include <cstddef>
#include <cstdint>

namespace hvk {

// Binding numbers of set 0, shared by every pass.
enum Binding : uint32_t {
    kFrame = 0,       // uniform FrameParams
    kPosition = 1,    // rgba32f image: world position, w = 1 where there is a surface
    kNormal = 2,      // rgba32f image: normal facing the viewer
    kTriangles = 3,   // storage: 3 vec4 per triangle (v0, v1, v2) -- all the shadow rays read
    kObjects = 4,     // storage: Object per object
    kShadow = 5,      // r32f image: shadow factor (blocked fraction)
    kTestCounts = 6,  // storage: uint per pixel, written only by the counting shadow variant
    kTriShading = 7,  // storage: 2 vec4 per triangle (normal, albedo), primary rays only
    kPhong = 8,       // rgba32f image: Phong colour
    kAmbient = 9,     // rgba32f image: ambient term alone
    kFinal = 10,      // rgba8 image: composited frame
    kBvhNodes = 11,   // storage: BvhNode per interior node (--accel bvh)
    kBvhIds = 12,     // storage: uint per triangle, BVH order -> scene order (primary shading)
    kBvhTexels = 13,  // uniform texel buffer: the same BvhNodes, RGBA32F, 4 texels per node
    kTriTexels = 14,  // uniform texel buffer: the triangles of kTriangles, RGBA32F, 3 texels each
    kBindingCount = 15
};

struct alignas(16) Vec4 {
    float x, y, z, w;
};
struct alignas(16) UVec4 {
    uint32_t x, y, z, w;
};

struct FrameParams {
    float view_proj[16];  // column-major, as GLSL mat4
    Vec4 eye;
    Vec4 cam_right;
    Vec4 cam_up;
    Vec4 cam_forward;
    Vec4 light;    // centre, radius
    Vec4 shading;  // ambient, diffuse, specular, shininess
    UVec4 dims;    // width, height, seed, triangle count
    UVec4 counts;  // object count, enclosure triangles skipped by shadow rays, enclosure triangles
    Vec4 ray;      // shadow-ray origin: fixed offset; ulp rule's absolute offset and its threshold
};
static_assert(sizeof(FrameParams) == 64 + 9 * 16, "FrameParams must match bindings.glsl");
static_assert(offsetof(FrameParams, eye) == 64 && offsetof(FrameParams, dims) == 160 &&
                  offsetof(FrameParams, ray) == 192,
              "FrameParams member offsets must match bindings.glsl");

// 48 bytes: the corners v0, v1, v2 (w unused), exactly the floats the caller gave. The
// watertight test needs each shared corner to be one float in every triangle around it, which
// v0 + (v1 - v0) is not; Moller-Trumbore forms its edges per test with the same float32
// subtractions the host made when this record held v0, e1, e2, so its answers are unchanged.
// Cost against the old layout's build, measured interleaved on an idle machine
// (scripts/measure_robust_cost.py --baseline-tree, bvh, 640x480, results/robust-cost.csv):
// 1.14x, 1.05x, 1.02x, 0.99x at steps 1, 5, 8, 10 (that baseline also predates the cone default
// and the behind-the-receiver rule, so this bounds the layout's cost rather than isolates it).
// Read from a storage buffer: through the texel view instead (HVK_FETCH_TEXEL) the shadow pass
// took 1.10x, 1.07x, 1.12x at steps 1, 5, 10 (results/triangle-fetch.csv), unlike the BVH nodes.
struct ShadowTriangle {
    Vec4 v0, v1, v2;
};
static_assert(sizeof(ShadowTriangle) == 48, "ShadowTriangle is 3 vec4 in bindings.glsl");

struct Object {  // 32 bytes
    Vec4 sphere;
    UVec4 range;  // first triangle, count
};
static_assert(sizeof(Object) == 32 && offsetof(Object, range) == 16, "Object must match bindings.glsl");

// Two child boxes per node, 64 bytes (see bvh.hpp and glsl/common/bvh.glsl). Traversal reads
// nodes through a uniform texel buffer by default (HVK_FETCH_TEXEL): on lavapipe a storage-buffer
// read whose address differs per lane is a scalar loop, a texel fetch is not. Measured in one
// process, interleaved, 640x480 spp 3 (results/bvh-node-fetch.csv): the shadow pass takes 0.72x,
// 0.74x and 0.80x the storage-buffer time at steps 5, 8 and 10.
//   left_min.xyz / left_max.xyz: left child's box; left_min.w: its reference (uint bits: node
//   index, or kBvhLeafBit | first triangle); left_max.w: its leaf triangle count. Same for right.
struct BvhNode {
    Vec4 left_min, left_max, right_min, right_max;
};
static_assert(sizeof(BvhNode) == 64, "BvhNode is 4 vec4 in bvh.glsl");

struct TriShading {  // 32 bytes
    Vec4 normal, albedo;
};
static_assert(sizeof(TriShading) == 32, "TriShading is 2 vec4 in bindings.glsl");

struct RasterVertex {  // 48 bytes, one per triangle corner (flat shading: no sharing)
    Vec4 position, normal, albedo;
};
static_assert(sizeof(RasterVertex) == 48, "RasterVertex must match raster.vert inputs");

}  // namespace hvk
