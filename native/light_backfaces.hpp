// The light-backface skip (HVK_SKIP_LIGHTBACKFACES): the shadow BVH (or grid) leaves out every face
// of the scene's closed meshes whose plane has the whole light ball behind it.
//
// Why it is exact: a shadow segment runs from its origin to a point of the light ball. Where it
// crosses such a face it crosses against the face's outward normal, so it enters the solid there;
// its end lies outside every mesh (the ball is clear of their bounds), so it must leave the solid
// again before it ends, through a face whose outward normal has a positive component along the
// segment: one with part of the ball in front of its plane, which stays in the tree. The watertight
// test finds that crossing too (meshes closed edge for edge, bit for bit), so every segment that
// meets a face left out meets a face kept, and any-hit answers are the same. Moller-Trumbore can
// miss a crossing through an edge, and closest-hit camera rays (--primary ray) need the nearest
// face, so the skip is applied only with the watertight test and the raster pass.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "hybridvk.h"
#include "layouts.hpp"

namespace hvk {
struct SceneBuffers;

// Whether the skip is asked for and provably exact for this configuration of the scene.
bool light_backface_skip_exact(const hvk_config& cfg, const SceneBuffers& scene);

// Of triangles [first, first + count) of `tris`, the indices of those the skip keeps: all but the
// faces whose plane the light ball (centre xyz, radius) lies wholly behind, by a margin far above
// the float rounding of the device's light points. A degenerate triangle, which has no plane, is kept.
std::vector<uint32_t> light_facing_triangles(const std::vector<ShadowTriangle>& tris, uint32_t first, uint32_t count,
                                             const std::array<float, 4>& light);

}  // namespace hvk
