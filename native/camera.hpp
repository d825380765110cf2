// The frame's parameters (glsl/common/frame.glsl FrameParams) from a configuration: the camera's
// view and projection, the light, the shading terms and the scene-derived ray constants.
#pragma once
#include <array>

#include "hybridvk.h"
#include "layouts.hpp"

namespace hvk {
struct SceneBuffers;
struct MapPlan;
// The camera's view and projection as the raster pass gets it (column-major, float): also what the
// host's occlusion skip projects with (occlusion.hpp).
std::array<float, 16> view_projection(const hvk_config& c);
// skip_enclosure: the enclosure skip applies (its triangle count goes to the shadow rays); map:
// the shadow map's plan (its depth scale goes to the map and its lookup), null with rays.
FrameParams frame_params(const hvk_config& c, const SceneBuffers& scene, bool skip_enclosure, const MapPlan* map);
}  // namespace hvk
