#include "camera.hpp"

#include <algorithm>
#include <cmath>

#include "check.hpp"
#include "scene.hpp"
#include "shadow_map.hpp"
#include "vec3d.hpp"

namespace hvk {

namespace {
Vec4 vec4(Vec3d a, double s = 1.0, float w = 0.0f) { return {float(a.x * s), float(a.y * s), float(a.z * s), w}; }

struct CameraBasis {
    Vec3d eye, forward, right, up;
    double tan_half, aspect;
};
CameraBasis camera_basis(const hvk_config& c) {
    const Vec3d eye{c.eye[0], c.eye[1], c.eye[2]};
    const Vec3d forward = normalized(sub({c.target[0], c.target[1], c.target[2]}, eye));
    const Vec3d right0 = cross(forward, {c.up[0], c.up[1], c.up[2]});
    if (!(dot(right0, right0) > 0.0)) fail(HVK_ERROR_INVALID_ARGUMENT, "camera up is parallel to the view direction");
    const Vec3d right = normalized(right0);
    return {eye,
            forward,
            right,
            cross(right, forward),
            std::tan(c.fov_y_deg * M_PI / 360.0),
            double(c.width) / double(c.height)};
}
std::array<float, 16> view_projection(const CameraBasis& basis, const hvk_config& c) {
    const auto [eye, forward, right, up, tan_half, aspect] = basis;

    // View: rows right, up, -forward (right-handed, camera looks down -z).
    const double view[4][4] = {{right.x, right.y, right.z, -dot(right, eye)},
                               {up.x, up.y, up.z, -dot(up, eye)},
                               {-forward.x, -forward.y, -forward.z, dot(forward, eye)},
                               {0, 0, 0, 1}};
    // Vulkan clip space: y points down (row 0 is the top row), depth 0 at z_near, 1 at z_far.
    const double n = c.z_near, f = c.z_far;
    const double proj[4][4] = {{1.0 / (tan_half * aspect), 0, 0, 0},
                               {0, -1.0 / tan_half, 0, 0},
                               {0, 0, f / (n - f), n * f / (n - f)},
                               {0, 0, -1, 0}};
    std::array<float, 16> m{};
    for (int col = 0; col < 4; ++col)
        for (int row = 0; row < 4; ++row) {
            double s = 0;
            for (int k = 0; k < 4; ++k) s += proj[row][k] * view[k][col];
            m[col * 4 + row] = float(s);  // GLSL mat4 is column-major
        }
    return m;
}
}  // namespace

std::array<float, 16> view_projection(const hvk_config& c) { return view_projection(camera_basis(c), c); }

FrameParams frame_params(const hvk_config& c, const SceneBuffers& scene, bool skip_enclosure, const MapPlan* map) {
    const CameraBasis basis = camera_basis(c);
    const auto [eye, forward, right, up, tan_half, aspect] = basis;
    FrameParams p{};
    const std::array<float, 16> m = view_projection(basis, c);
    std::copy(m.begin(), m.end(), p.view_proj);
    p.eye = vec4(eye);
    p.cam_right = vec4(right, tan_half * aspect);
    p.cam_up = vec4(up, tan_half);
    p.cam_forward = vec4(forward);
    p.light = {c.light_center[0], c.light_center[1], c.light_center[2], c.light_radius};
    p.shading = {c.ambient, c.diffuse, c.specular, c.shininess};
    p.dims = {c.width, c.height, c.seed, scene.triangle_count};
    const uint32_t thread_root = scene.bvh ? 4 * scene.bvh->stats.nodes : 0;  // layouts.hpp BvhThreadEntry
    p.counts = {scene.object_count, skip_enclosure ? scene.enclosure_triangles : 0, scene.enclosure_triangles,
                thread_root};
    p.ray = {c.shadow_offset, scene.ulp_origin_offset, scene.ulp_origin_threshold, 0};
    if (map != nullptr) p.map = {1.0f / map->far, float(c.map_size), map->nearest, c.map_bias};
    if (c.accel == HVK_ACCEL_GRID && scene.grid) {
        p.grid_lo = scene.grid->frame.lo;
        p.grid_cell = scene.grid->frame.cell_size;
        p.grid_dims = scene.grid->frame.dims;
    }
    return p;
}

}  // namespace hvk
