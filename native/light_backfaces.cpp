#include "light_backfaces.hpp"

#include <algorithm>
#include <cmath>

#include "hvk_constants.h"
#include "scene.hpp"
#include "vec3d.hpp"

namespace hvk {

namespace {
// Margins relative to the scene's scale: a light point the device computes in float lies within
// a few ulps of the ball, far inside 1e-4 of the coordinates' magnitude.
constexpr double kPlaneMargin = 1e-4;
constexpr double kClearMargin = 1e-3;
}  // namespace

bool light_backface_skip_exact(const hvk_config& cfg, const SceneBuffers& scene) {
    if (!(cfg.skips & HVK_SKIP_LIGHTBACKFACES) || (cfg.accel != HVK_ACCEL_BVH && cfg.accel != HVK_ACCEL_GRID) ||
        cfg.primary != HVK_PRIMARY_RASTER || cfg.intersect != HVK_INTERSECT_WATERTIGHT || !scene.meshes.closed_outward)
        return false;
    // The ball clear of the meshes' bounds, so every segment ends outside every mesh.
    const std::array<double, 6>& b = scene.meshes.box;
    double gap2 = 0, scale = cfg.light_radius;
    for (int a = 0; a < 3; ++a) {
        const double c = cfg.light_center[a];
        const double d = std::max({b[a] - c, 0.0, c - b[3 + a]});
        gap2 += d * d;
        scale = std::max({scale, std::fabs(c), std::fabs(b[a]), std::fabs(b[3 + a])});
    }
    return std::sqrt(gap2) > double(cfg.light_radius) + kClearMargin * scale;
}

std::vector<uint32_t> light_facing_triangles(const std::vector<ShadowTriangle>& tris, uint32_t first, uint32_t count,
                                             const std::array<float, 4>& light) {
    const Vec3d c{light[0], light[1], light[2]};
    const double r = light[3];
    const double c_size = std::max({std::fabs(c.x), std::fabs(c.y), std::fabs(c.z)});
    std::vector<uint32_t> kept;
    kept.reserve(count);
    for (uint32_t i = first; i < first + count; ++i) {
        const ShadowTriangle& t = tris[i];
        const Vec3d v0 = corner(t.v0);
        const Vec3d n = cross(sub(corner(t.v1), v0), sub(corner(t.v2), v0));
        const double len = std::sqrt(dot(n, n));
        const double v_size = std::max({std::fabs(v0.x), std::fabs(v0.y), std::fabs(v0.z)});
        const double margin = kPlaneMargin * (r + c_size + v_size);
        // The signed distance of the centre from the plane, outward positive.
        const bool behind = len > 0 && dot(n, sub(c, v0)) / len < -(r + margin);
        if (!behind) kept.push_back(i);
    }
    return kept;
}

}  // namespace hvk
