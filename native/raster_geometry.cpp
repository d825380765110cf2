#include "raster_geometry.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "backfaces.hpp"
#include "camera.hpp"
#include "occlusion.hpp"
#include "scene.hpp"
#include "vec3d.hpp"

namespace hvk {

namespace {

// The scene's vertex records and corners, object by object in the configured order, each record
// where its first corner comes (so the draw reads its vertices in order, as the scene's own order
// does; measured: nearest-first corners over the scene's record order cost more than they save).
// The enclosure (object 0 when the scene has one) stays first: the raster pass draws it without
// culling. With the back-face skip the meshes' clear back faces are left out here: the device
// would cull them, after shading their corners and assembling them on the one thread that bins.
// Objects flagged in `hidden` (the occlusion skip) are left out whole.
struct DrawGeometry {
    std::vector<RasterVertex> vertices;
    std::vector<uint32_t> indices;
};
DrawGeometry draw_geometry(const SceneBuffers& scene, const hvk_config& cfg, bool skip_backfaces,
                           const std::vector<Facing>& facing, const std::vector<uint8_t>& hidden) {
    const std::vector<Object>& objects = scene.host_objects;
    std::vector<uint32_t> order(objects.size());
    std::iota(order.begin(), order.end(), 0u);
    if (cfg.draw_order == HVK_DRAW_ORDER_NEAR_FIRST) {
        // Nearest first, so that the depth test rejects hidden fragments before they are shaded.
        std::vector<double> near(objects.size());
        const Vec3d eye{cfg.eye[0], cfg.eye[1], cfg.eye[2]};
        for (size_t k = 0; k < objects.size(); ++k) {
            const Vec3d d = sub(corner(objects[k].sphere), eye);
            near[k] = std::sqrt(dot(d, d)) - double(objects[k].sphere.w);
        }
        const auto first = order.begin() + (scene.enclosure_triangles > 0 ? 1 : 0);
        std::stable_sort(first, order.end(), [&](uint32_t a, uint32_t b) { return near[a] < near[b]; });
    }
    constexpr uint32_t kUnplaced = ~0u;
    std::vector<uint32_t> placed(scene.host_vertices.size(), kUnplaced);
    DrawGeometry g;
    g.vertices.reserve(scene.host_vertices.size());
    g.indices.reserve(scene.host_corner_vertex.size());
    const std::vector<uint32_t>& corners = scene.host_corner_vertex;
    for (uint32_t k : order) {
        if (hidden[k]) continue;
        const UVec4& range = objects[k].range;
        const bool culled = skip_backfaces && (k > 0 || scene.enclosure_triangles == 0);
        for (size_t t = range.x; t < size_t(range.x) + range.y; ++t) {
            // a clear back face of a closed mesh lies behind a front face of it: at most a
            // depth-buffer tie (backfaces.hpp)
            if (culled && facing[t] == Facing::Back) continue;
            for (size_t c = 3 * t; c < 3 * t + 3; ++c) {
                const uint32_t v = corners[c];
                if (placed[v] == kUnplaced) {
                    placed[v] = static_cast<uint32_t>(g.vertices.size());
                    g.vertices.push_back(scene.host_vertices[v]);
                }
                g.indices.push_back(placed[v]);
            }
        }
    }
    return g;
}

}  // namespace

void ensure_raster_geometry(const Context& ctx, SceneBuffers& scene, const hvk_config& cfg, bool skip_backfaces,
                            bool skip_occluded) {
    RasterGeometry& r = scene.raster;
    const std::array<float, 3> eye{cfg.eye[0], cfg.eye[1], cfg.eye[2]};
    const std::array<float, 16> view_proj = view_projection(cfg);
    const bool same_view =
        !skip_occluded || (r.view_proj == view_proj && r.width == cfg.width && r.height == cfg.height);
    if (r.made && r.eye == eye && r.order == cfg.draw_order && r.skip_backfaces == skip_backfaces &&
        r.skip_occluded == skip_occluded && same_view)
        return;
    r.made = false;  // until both buffers exist (a failed upload leaves none bound)
    const std::vector<Facing> facing =
        skip_backfaces || skip_occluded ? clear_facings(scene, cfg.eye) : std::vector<Facing>{};
    const std::vector<uint8_t> hidden = skip_occluded ? occluded_objects(scene, cfg, view_proj, facing)
                                                      : std::vector<uint8_t>(scene.host_objects.size(), 0);
    const DrawGeometry g = draw_geometry(scene, cfg, skip_backfaces, facing, hidden);
    r.vertices = make_uploaded_buffer(ctx, g.vertices.data(), g.vertices.size() * sizeof(RasterVertex),
                                      VK_BUFFER_USAGE_VERTEX_BUFFER_BIT);
    r.indices = make_uploaded_buffer(ctx, g.indices.data(), g.indices.size() * sizeof(uint32_t),
                                     VK_BUFFER_USAGE_INDEX_BUFFER_BIT);
    r.index_count = static_cast<uint32_t>(g.indices.size());
    r.eye = eye;
    r.order = cfg.draw_order;
    r.skip_backfaces = skip_backfaces;
    r.skip_occluded = skip_occluded;
    r.view_proj = view_proj;
    r.width = cfg.width;
    r.height = cfg.height;
    r.occluded_objects = static_cast<uint32_t>(std::count(hidden.begin(), hidden.end(), uint8_t{1}));
    r.made = true;
}

}  // namespace hvk
