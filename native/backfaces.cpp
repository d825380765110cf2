#include "backfaces.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <tuple>

#include "scene.hpp"
#include "vec3d.hpp"

namespace hvk {
namespace {
using Corner = std::array<uint32_t, 3>;  // a corner's coordinates as bits: equal only when identical

struct Edge {
    Corner from, to;
    uint32_t triangle;
    bool operator<(const Edge& o) const { return std::tie(from, to) < std::tie(o.from, o.to); }
};

Corner corner_bits(const Vec4& v) {
    Corner c{};
    std::memcpy(c.data(), &v, sizeof(c));
    return c;
}

uint32_t find_root(std::vector<uint32_t>& parent, uint32_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
}
}  // namespace

// A closed oriented surface crosses every line of sight an even number of times, alternately
// entering (front face) and leaving (back face); seen from outside, the nearest crossing enters.
// Its projection covers every pixel a back face covers with front faces too (the signed coverage
// of a closed surface's projected triangles sums to zero), so culling back faces changes no
// pixel's nearest surface. Only a depth-buffer tie can differ: where a back face and the front face
// in front of it round to the same depth at a silhouette, the uncull pass keeps whichever came first.
MeshClosure mesh_closure(const std::vector<ShadowTriangle>& tris, uint32_t first) {
    MeshClosure out;
    const uint32_t end = static_cast<uint32_t>(tris.size());
    if (end - first < 4) return out;  // no closed surface has fewer than four triangles
    std::vector<Edge> edges;
    edges.reserve(size_t(end - first) * 3);
    std::array<double, 6> box{HUGE_VAL, HUGE_VAL, HUGE_VAL, -HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
    for (uint32_t i = first; i < end; ++i) {
        const std::array<const Vec4*, 3> v{&tris[i].v0, &tris[i].v1, &tris[i].v2};
        for (int k = 0; k < 3; ++k) {
            edges.push_back({corner_bits(*v[k]), corner_bits(*v[(k + 1) % 3]), i - first});
            const double p[3] = {v[k]->x, v[k]->y, v[k]->z};
            for (int a = 0; a < 3; ++a) {
                box[a] = std::min(box[a], p[a]);
                box[3 + a] = std::max(box[3 + a], p[a]);
            }
        }
    }
    std::sort(edges.begin(), edges.end());
    std::vector<uint32_t> parent(end - first);
    std::iota(parent.begin(), parent.end(), 0u);
    for (size_t e = 0; e < edges.size(); ++e) {
        const Edge& d = edges[e];
        if (d.from == d.to) return out;                                                      // a degenerate edge
        if (e + 1 < edges.size() && !(d < edges[e + 1]) && !(edges[e + 1] < d)) return out;  // an edge twice
        const Edge reverse{d.to, d.from, 0};
        const auto it = std::lower_bound(edges.begin(), edges.end(), reverse);
        if (it == edges.end() || reverse < *it) return out;  // open, or wound inconsistently
        parent[find_root(parent, d.triangle)] = find_root(parent, it->triangle);
    }
    // Signed volume of each connected surface, float64: the sum of the tetrahedra (origin, v0, v1,
    // v2), positive when the surface faces outward.
    std::vector<double> volume(end - first, 0.0);
    for (uint32_t i = first; i < end; ++i) {
        const ShadowTriangle& t = tris[i];
        const double ax = t.v0.x, ay = t.v0.y, az = t.v0.z, bx = t.v1.x, by = t.v1.y, bz = t.v1.z;
        const double cx = t.v2.x, cy = t.v2.y, cz = t.v2.z;
        volume[find_root(parent, i - first)] +=
            ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx);
    }
    for (uint32_t i = 0; i < end - first; ++i)
        if (parent[i] == i && !(volume[i] > 0.0)) return out;
    out.closed_outward = true;
    out.box = box;
    return out;
}

bool backface_skip_exact(const hvk_config& cfg, const SceneBuffers& scene) {
    if (!(cfg.skips & HVK_SKIP_BACKFACES) || cfg.primary != HVK_PRIMARY_RASTER || !scene.meshes.closed_outward)
        return false;
    const double f[3] = {double(cfg.target[0]) - cfg.eye[0], double(cfg.target[1]) - cfg.eye[1],
                         double(cfg.target[2]) - cfg.eye[2]};
    const double len = std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
    if (!(len > 0.0)) return false;
    const std::array<double, 6>& b = scene.meshes.box;
    for (int corner = 0; corner < 8; ++corner) {
        double depth = 0.0;
        for (int a = 0; a < 3; ++a) depth += (b[(corner >> a & 1) * 3 + a] - cfg.eye[a]) * f[a] / len;
        // Every corner beyond the near plane, with a relative margin far above the float32
        // clip-space arithmetic that decides what is clipped.
        if (!(depth > double(cfg.z_near) * (1.0 + 1e-3) + 1e-5 * std::fabs(depth))) return false;
    }
    return true;
}

Facing clear_facing(const Vec4& a, const Vec4& b, const Vec4& c, const float* eye) {
    const Vec3d n = cross(sub(corner(b), corner(a)), sub(corner(c), corner(a)));
    const Vec3d v = sub({eye[0], eye[1], eye[2]}, corner(a));
    const double margin = kFacingMargin * std::sqrt(dot(n, n)) * std::sqrt(dot(v, v));
    const double side = dot(n, v);
    return side > margin ? Facing::Front : side < -margin ? Facing::Back : Facing::Unclear;
}

std::vector<Facing> clear_facings(const SceneBuffers& scene, const float* eye) {
    const std::vector<uint32_t>& corners = scene.host_corner_vertex;
    std::vector<Facing> out(corners.size() / 3);
    for (size_t t = 0; t < out.size(); ++t)
        out[t] =
            clear_facing(scene.host_vertices[corners[3 * t]].position, scene.host_vertices[corners[3 * t + 1]].position,
                         scene.host_vertices[corners[3 * t + 2]].position, eye);
    return out;
}

}  // namespace hvk
