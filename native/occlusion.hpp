// The occlusion skip (HVK_SKIP_OCCLUDED): objects the raster pass can leave out because no pixel
// can show them. Found on the host at configure, from the eye, as the back-face skip's triangles
// are (raster_geometry.hpp).
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "backfaces.hpp"
#include "hybridvk.h"

namespace hvk {
struct SceneBuffers;

// One flag an object: true where every pixel centre its projection could cover already holds,
// nearer by a rounding margin, a clearly front-facing triangle that the raster pass draws whatever
// it culls, or where no pixel centre lies under it at all. view_proj is the frame's matrix as the
// device gets it (column-major float, camera.hpp). The enclosure is never left out.
//
// Exact for the G-buffer: the depth test (LESS) keeps at each pixel the nearest fragment, whatever
// the order, and a left-out object's fragments all lie behind the depth already written there.
// The triangle that sets the host's depth at a pixel is never one of a left-out object's (its own
// depth would have to lie in front of itself), so what the host counts on is drawn.
// `facing`: each triangle's clear_facing from the eye (backfaces.hpp).
std::vector<uint8_t> occluded_objects(const SceneBuffers& scene, const hvk_config& cfg,
                                      const std::array<float, 16>& view_proj, const std::vector<Facing>& facing);
}  // namespace hvk
