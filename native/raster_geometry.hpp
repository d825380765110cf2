// The raster pass's vertex and index buffers: the scene's records and corners in the configured
// draw order (hvk_config.draw_order), without the clear back faces where the back-face skip
// applies and without the hidden objects where the occlusion skip does (occlusion.hpp). Made at
// configure from the eye, kept in the scene for the next configuration with the same eye, order
// and skips (and, with the occlusion skip, the same view and resolution).
#pragma once
#include <array>
#include <cstdint>

#include "buffers.hpp"
#include "hybridvk.h"

namespace hvk {
class Context;
struct SceneBuffers;

struct RasterGeometry {
    Buffer vertices, indices;
    uint32_t index_count = 0;
    // what they were made for
    std::array<float, 3> eye{};
    uint32_t order = 0;
    bool skip_backfaces = false;
    bool skip_occluded = false;
    std::array<float, 16> view_proj{};  // with skip_occluded: the view it was made for, and the resolution
    uint32_t width = 0, height = 0;
    uint32_t occluded_objects = 0;  // left out as hidden
    bool made = false;
};

// Makes scene.raster for the configuration unless it is already made for the same eye, order and skips.
void ensure_raster_geometry(const Context& ctx, SceneBuffers& scene, const hvk_config& cfg, bool skip_backfaces,
                            bool skip_occluded);
}  // namespace hvk
