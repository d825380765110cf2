// The back-face skip's proof: the raster pass may cull the back faces of the scene's meshes (every
// triangle but the enclosure's) only where no back face can be the nearest surface at any pixel.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "hybridvk.h"
#include "layouts.hpp"

namespace hvk {
struct SceneBuffers;

// What the skip needs to know of the meshes, found once per scene.
struct MeshClosure {
    // Every edge (corners compared bit for bit) shared by exactly two triangles that traverse it in
    // opposite directions, and every connected surface of positive signed volume: closed surfaces
    // whose corners wind counter-clockwise seen from outside.
    bool closed_outward = false;
    std::array<double, 6> box{};  // the meshes' bounds: min xyz, max xyz
};

// The triangles [first, end) of `tris`.
MeshClosure mesh_closure(const std::vector<ShadowTriangle>& tris, uint32_t first);

// Which side of a triangle's plane the eye is on, where it is clearly so: by more than
// kFacingMargin, the angle it sees the plane at (radians). Then the device, whose facing comes from
// the projected corners, finds the same but for a sliver whose projected area rounds to the other
// sign. The host leaves clear back faces out of the raster pass's draw (raster_geometry.cpp), and
// counts on clear front faces being drawn whatever the device culls (occlusion.cpp).
enum class Facing { Front, Back, Unclear };
constexpr double kFacingMargin = 1e-4;
Facing clear_facing(const Vec4& a, const Vec4& b, const Vec4& c, const float* eye);
// clear_facing of each of the scene's triangles (host_corner_vertex order), found once for both skips.
std::vector<Facing> clear_facings(const SceneBuffers& scene, const float* eye);

// True when the configuration asks for the back-face skip, the raster pass draws the primaries, the
// meshes are closed and face outward, and their bounding box lies wholly beyond the near plane (so
// the camera is outside every surface and clipping opens none).
bool backface_skip_exact(const hvk_config& cfg, const SceneBuffers& scene);
}  // namespace hvk
