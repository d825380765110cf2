#include "scene.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <unordered_map>

#include "check.hpp"
#include "enclosure.hpp"
#include "receiver_faces.hpp"

namespace hvk {

namespace {
bool finite3(const float* v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

// Per-triangle attributes reach the shading of every pass: a NaN there would leave the frame.
void need_finite_rows(const float* rows, uint32_t count, const char* what) {
    for (size_t i = 0; i < size_t(count) * 3; ++i)
        if (!std::isfinite(rows[i]))
            fail(HVK_ERROR_INVALID_ARGUMENT, "triangle " + std::to_string(i / 3) + " has a non-finite " + what);
}

void set_ulp_origin(float max_abs, SceneBuffers& scene) {
    const UlpOrigin rule = ulp_origin(max_abs);
    scene.ulp_origin_threshold = rule.threshold;
    scene.ulp_origin_offset = rule.offset;
    // Each coordinate moves by at most HVK_OFFSET_ULPS ulps of the largest: a length of at most twice that.
    const float top_ulp = std::nextafter(max_abs, std::numeric_limits<float>::infinity()) - max_abs;
    scene.ulp_origin_reach = 2.0 * HVK_OFFSET_ULPS * double(top_ulp);
}
}  // namespace

// The ulp origin rule's absolute fallback (origin.glsl): coordinates below 1/32 of the scene's
// largest one move by HVK_OFFSET_ULPS ulps of that threshold times n, the offset the ulp rule
// itself gives there. Both scale with the scene, so a scaled scene gets a scaled offset.
UlpOrigin ulp_origin(float max_abs) {
    const float threshold = std::max(max_abs / 32.0f, std::numeric_limits<float>::min());
    const float ulp = std::nextafter(threshold, std::numeric_limits<float>::infinity()) - threshold;
    return {threshold, float(HVK_OFFSET_ULPS) * ulp};
}

std::vector<ShadowTriangle> shadow_triangles(const float* positions, uint32_t count) {
    std::vector<ShadowTriangle> out(count);
    for (uint32_t i = 0; i < count; ++i) {
        const float* p = positions + size_t(i) * 9;
        for (int k = 0; k < 9; ++k)
            if (!std::isfinite(p[k]))
                fail(HVK_ERROR_INVALID_ARGUMENT,
                     "triangle " + std::to_string(i) + " has a non-finite vertex coordinate");
        out[i] = {{p[0], p[1], p[2], 0.0f}, {p[3], p[4], p[5], 0.0f}, {p[6], p[7], p[8], 0.0f}};
    }
    return out;
}

HostScene prepare_scene(const Context& ctx, const float* positions, const float* normals, const float* albedo,
                        uint32_t triangle_count, const float* spheres, const uint32_t* ranges, uint32_t object_count,
                        uint32_t enclosure_triangles) {
    if (triangle_count == 0) fail(HVK_ERROR_INVALID_ARGUMENT, "scene has no triangles");
    if (object_count == 0) fail(HVK_ERROR_INVALID_ARGUMENT, "scene has no objects");
    if (positions == nullptr || normals == nullptr || albedo == nullptr || spheres == nullptr || ranges == nullptr)
        fail(HVK_ERROR_INVALID_ARGUMENT, "null scene array");
    need_finite_rows(normals, triangle_count, "normal");
    need_finite_rows(albedo, triangle_count, "albedo");
    uint32_t expected_first = 0;
    for (uint32_t k = 0; k < object_count; ++k) {
        if (ranges[2 * k] != expected_first || ranges[2 * k + 1] > triangle_count - expected_first)
            fail(HVK_ERROR_INVALID_ARGUMENT,
                 "object " + std::to_string(k) + ": triangle ranges must be contiguous and cover every triangle once");
        expected_first += ranges[2 * k + 1];
    }
    if (expected_first != triangle_count)
        fail(HVK_ERROR_INVALID_ARGUMENT, "object ranges cover " + std::to_string(expected_first) + " of " +
                                             std::to_string(triangle_count) + " triangles");
    if (enclosure_triangles != 0 && enclosure_triangles != ranges[1])
        fail(HVK_ERROR_INVALID_ARGUMENT,
             "the enclosure must be object 0, exactly: " + std::to_string(enclosure_triangles) +
                 " triangles vs object 0's " + std::to_string(ranges[1]));
    const VkDeviceSize triangle_bytes = VkDeviceSize(triangle_count) * sizeof(ShadowTriangle);
    if (triangle_bytes > ctx.info().max_storage_buffer_range)
        fail(HVK_ERROR_UNSUPPORTED, std::to_string(triangle_count) + " triangles need " +
                                        std::to_string(triangle_bytes) +
                                        " bytes, above the device's maxStorageBufferRange " +
                                        std::to_string(ctx.info().max_storage_buffer_range));

    HostScene host;
    host.triangles = shadow_triangles(positions, triangle_count);
    host.enclosure_triangles = enclosure_triangles;
    std::vector<RasterVertex>& vertices = host.vertices;
    std::vector<TriShading>& shading = host.shading;
    shading.resize(triangle_count);
    host.corner_vertex.resize(size_t(triangle_count) * 3);
    vertices.reserve(size_t(triangle_count) * 3);
    // Corners with the same record (position, normal, albedo; bit for bit) share one vertex: the
    // raster pass draws indexed and shades each once (a box face's two triangles share two corners).
    struct RecordHash {
        size_t operator()(const std::array<uint32_t, 12>& r) const {
            uint64_t h = 1469598103934665603ull;
            for (uint32_t w : r) h = (h ^ w) * 1099511628211ull;
            return size_t(h);
        }
    };
    std::unordered_map<std::array<uint32_t, 12>, uint32_t, RecordHash> seen;
    seen.reserve(size_t(triangle_count) * 2);
    float& max_abs = host.max_abs;
    for (size_t k = 0; k < size_t(triangle_count) * 9; ++k) max_abs = std::max(max_abs, std::fabs(positions[k]));
    const UlpOrigin rule = ulp_origin(max_abs);
    const std::vector<float> receiver_tags =
        receiver_face_tags(host.triangles, normals, ranges, object_count, rule.threshold, rule.offset);
    for (uint32_t i = 0; i < triangle_count; ++i) {
        const float* p = positions + size_t(i) * 9;
        const float* n = normals + size_t(i) * 3;
        const float* a = albedo + size_t(i) * 3;
        for (int c = 0; c < 3; ++c) {
            const RasterVertex v{{p[3 * c], p[3 * c + 1], p[3 * c + 2], 1.0f},
                                 {n[0], n[1], n[2], receiver_tags[i]},
                                 {a[0], a[1], a[2], 1.0f}};
            std::array<uint32_t, 12> key{};
            std::memcpy(key.data(), &v, sizeof(v));
            const auto [it, fresh] = seen.try_emplace(key, static_cast<uint32_t>(vertices.size()));
            if (fresh) vertices.push_back(v);
            host.corner_vertex[size_t(i) * 3 + c] = it->second;
        }
        shading[i] = {{n[0], n[1], n[2], 0.0f}, {a[0], a[1], a[2], 1.0f}};
    }
    std::vector<Object>& objects = host.objects;
    objects.resize(object_count);
    for (uint32_t k = 0; k < object_count; ++k) {
        const float* s = spheres + size_t(k) * 4;
        if (!finite3(s) || !(s[3] >= 0.0f && std::isfinite(s[3])))
            fail(HVK_ERROR_INVALID_ARGUMENT, "object " + std::to_string(k) + " has a non-finite bounding sphere");
        // The cull must never reject a segment that hits the object, whatever float rounding does
        // in hit_sphere(): pad by a relative margin far above its error (a few ulps of the
        // largest coordinate involved).
        const float centre_mag = std::max({std::fabs(s[0]), std::fabs(s[1]), std::fabs(s[2])});
        const float pad = 1e-5f * (s[3] + std::max(centre_mag, max_abs));
        objects[k] = {{s[0], s[1], s[2], s[3] + pad}, {ranges[2 * k], ranges[2 * k + 1], 0, 0}};
    }
    return host;
}

std::unique_ptr<SceneBuffers> upload_scene(const Context& ctx, HostScene&& host) {
    const std::vector<TriShading>& shading = host.shading;
    const std::vector<Object>& objects = host.objects;
    const uint32_t triangle_count = static_cast<uint32_t>(host.triangles.size());
    const VkDeviceSize triangle_bytes = VkDeviceSize(triangle_count) * sizeof(ShadowTriangle);
    auto scene = std::make_unique<SceneBuffers>();
    scene->triangles =
        make_uploaded_buffer(ctx, host.triangles.data(), triangle_bytes,
                             VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT);
    scene->triangle_texels = make_texel_view(ctx, scene->triangles);
    scene->triangle_texels_whole = texel_view_whole(ctx, scene->triangles);
    scene->objects =
        make_uploaded_buffer(ctx, objects.data(), objects.size() * sizeof(Object), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    scene->tri_shading = make_uploaded_buffer(ctx, shading.data(), shading.size() * sizeof(TriShading),
                                              VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    scene->triangle_count = triangle_count;
    scene->object_count = static_cast<uint32_t>(objects.size());
    scene->enclosure_triangles = host.enclosure_triangles;
    set_ulp_origin(host.max_abs, *scene);
    find_enclosure_planes(host.triangles, host.enclosure_triangles, *scene);
    scene->meshes = mesh_closure(host.triangles, host.enclosure_triangles);
    scene->host_triangles = std::move(host.triangles);
    scene->host_objects = std::move(host.objects);
    scene->host_vertices = std::move(host.vertices);
    scene->host_corner_vertex = std::move(host.corner_vertex);
    return scene;
}

void ensure_map_vertices(const Context& ctx, SceneBuffers& scene) {
    if (scene.map_vertices.buffer) return;
    scene.map_vertices =
        make_uploaded_buffer(ctx, scene.host_vertices.data(), scene.host_vertices.size() * sizeof(RasterVertex),
                             VK_BUFFER_USAGE_VERTEX_BUFFER_BIT);
}

RayTriangles ray_triangles(const SceneBuffers& scene, uint32_t accel) {
    if (accel == HVK_ACCEL_BVH)
        return {scene.bvh->triangles.buffer, scene.bvh->triangle_texels, scene.bvh->triangle_texels_whole};
    if (accel == HVK_ACCEL_GRID)
        return {scene.grid->triangles.buffer, scene.grid->triangle_texels, scene.grid->triangle_texels_whole};
    return {scene.triangles.buffer, scene.triangle_texels, scene.triangle_texels_whole};
}

}  // namespace hvk
