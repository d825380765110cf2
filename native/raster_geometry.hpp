// The raster pass's vertex and index buffers: the scene's records and corners in the configured
// draw order (hvk_config.draw_order), without the clear back faces where the back-face skip
// applies. Made at configure from the eye, kept in the scene for the next configuration with the
// same eye, order and skip.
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
    bool made = false;
};

// Makes scene.raster for the configuration unless it is already made for the same eye, order and skip.
void ensure_raster_geometry(const Context& ctx, SceneBuffers& scene, const hvk_config& cfg, bool skip_backfaces);
}  // namespace hvk
