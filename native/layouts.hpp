// Host mirrors of the GPU data layouts (glsl/common/frame.glsl, triangles.glsl, accel_spheres.glsl,
// bvh.glsl, primary.comp, raster.vert). Sizes and offsets are checked here so a change on one side
// without the other fails to compile. Binding numbers: hvk_constants.h.
#pragma once
#include <cstddef>
#include <cstdint>

namespace hvk {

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
    UVec4 counts;  // object count, enclosure triangles skipped by shadow rays, enclosure triangles, threaded BVH root
                   // texel
    Vec4 ray;      // shadow-ray origin: fixed offset; ulp rule's absolute offset and its threshold
    Vec4 map;      // shadow map (0 with rays): 1 / far, face size in texels, nearest blocker distance, bias
    Vec4 grid_lo;  // --accel grid (0 otherwise): grid.hpp GridFrame
    Vec4 grid_cell;
    UVec4 grid_dims;
};
static_assert(sizeof(FrameParams) == 64 + 13 * 16, "FrameParams must match frame.glsl");
static_assert(offsetof(FrameParams, eye) == 64 && offsetof(FrameParams, dims) == 160 &&
                  offsetof(FrameParams, ray) == 192 && offsetof(FrameParams, grid_lo) == 224 &&
                  offsetof(FrameParams, grid_dims) == 256,
              "FrameParams member offsets must match frame.glsl");

// 48 bytes: the corners v0, v1, v2 (w unused), exactly the floats the caller gave. The
// watertight test needs each shared corner to be one float in every triangle around it, which
// v0 + (v1 - v0) is not; Moller-Trumbore forms its edges per test with the same float32
// subtractions the host made when this record held v0, e1, e2, so its answers are unchanged.
// Its cost, and why triangles are read from a storage buffer rather than the texel view:
// docs/decisions.md ("Triangles stored as corners", "Triangles in a storage buffer").
struct ShadowTriangle {
    Vec4 v0, v1, v2;
};
static_assert(sizeof(ShadowTriangle) == 48, "ShadowTriangle is 3 vec4 in triangles.glsl");

struct Object {  // 32 bytes
    Vec4 sphere;
    UVec4 range;  // first triangle, count
};
static_assert(sizeof(Object) == 32 && offsetof(Object, range) == 16, "Object must match accel_spheres.glsl");

// Two child boxes per node, 64 bytes (see bvh.hpp and glsl/common/bvh.glsl). Traversal reads
// nodes through a uniform texel buffer by default (HVK_FETCH_TEXEL): on lavapipe a storage-buffer
// read whose address differs per lane is a scalar loop, a texel fetch is not (measured:
// docs/decisions.md, "BVH nodes through a texel buffer").
//   left_min.xyz / left_max.xyz: left child's box; left_min.w: its reference (uint bits: node
//   index, or HVK_BVH_LEAF_BIT | first triangle); left_max.w: its leaf triangle count, or for an
//   interior child the texel of its BvhThreadEntry (0 as built; written when threaded, bvh_thread.hpp).
//   Same for right.
struct BvhNode {
    Vec4 left_min, left_max, right_min, right_max;
};
static_assert(sizeof(BvhNode) == 64, "BvhNode is 4 vec4 in bvh.glsl");

// The same tree threaded for order-free walks (Smits 1998, "Efficiency issues for ray tracing":
// skip pointers), one box per entry in depth-first order behind the BvhNodes in the same buffer.
// A walk that enters an interior box goes on to the next entry (its first child), one that misses
// it jumps to its skip texel (past its subtree); after a leaf it goes on to the next entry.
//   min.xyz / max.xyz: the box, with the same bits as in its parent's BvhNode; min.w: the skip
//   texel (interior), or HVK_BVH_LEAF_BIT | first triangle (leaf); max.w: the leaf triangle count.
struct BvhThreadEntry {
    Vec4 min, max;
};
static_assert(sizeof(BvhThreadEntry) == 32, "BvhThreadEntry is 2 vec4 in bvh.glsl");

struct TriShading {  // 32 bytes
    Vec4 normal, albedo;
};
static_assert(sizeof(TriShading) == 32, "TriShading is 2 vec4 in primary.comp");

struct RasterVertex {  // 48 bytes; corners with the same record share one (scene.cpp)
    Vec4 position;
    Vec4 normal;  // w: the triangle's receiver tag (receiver_faces.hpp)
    Vec4 albedo;
};
static_assert(sizeof(RasterVertex) == 48, "RasterVertex must match raster.vert inputs");

}  // namespace hvk
