// Sanitizer driver (built only with -DHVK_SANITIZE=ON; run by `make sanitize`): create -> set_scene
// -> configure -> render -> read back -> destroy, many times, through the C ABI alone, with the
// error paths in between: null and malformed arguments, calls out of order, refused
// configurations (an over-large resolution, lavapipe's loop cap). AddressSanitizer and
// LeakSanitizer check every byte the library touches; the validation layer (on in every tenth
// cycle, HYBRIDVK_VALIDATION_LOG=1 prints what it says) checks every Vulkan object is destroyed.
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "hybridvk.h"

namespace {

int g_error_paths = 0;

void expect(int status, int want, const char* what) {
    if (status != want) {
        std::fprintf(stderr, "cycles: %s: status %d, expected %d (%s)\n", what, status, want, hvk_last_error());
        std::exit(1);
    }
    if (want != HVK_OK) {
        if (hvk_last_error()[0] == '\0') {
            std::fprintf(stderr, "cycles: %s: failed without a message\n", what);
            std::exit(1);
        }
        ++g_error_paths;
    }
}

// Two boxes as the thesis scene has them: the room (object 0, wound inward, the enclosure) and one
// box inside it (wound outward) that casts a shadow on the floor.
struct Scene {
    std::vector<float> positions, normals, albedo, spheres;
    std::vector<uint32_t> ranges;
    uint32_t triangles = 0;
};

void add_box(Scene& s, const std::array<float, 3>& lo, const std::array<float, 3>& hi, bool inward) {
    static const int kFaces[12][3] = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 4, 6}, {0, 6, 2},
                                      {1, 3, 7}, {1, 7, 5}, {0, 1, 5}, {0, 5, 4}, {2, 6, 7}, {2, 7, 3}};
    float corner[8][3];
    for (int i = 0; i < 8; ++i)
        for (int a = 0; a < 3; ++a) corner[i][a] = (i >> a) & 1 ? hi[a] : lo[a];
    s.ranges.push_back(s.triangles);
    s.ranges.push_back(12);
    for (const auto& face : kFaces) {
        const int c0 = face[0], c1 = inward ? face[2] : face[1], c2 = inward ? face[1] : face[2];
        for (int c : {c0, c1, c2})
            for (int a = 0; a < 3; ++a) s.positions.push_back(corner[c][a]);
        float e1[3], e2[3];
        for (int a = 0; a < 3; ++a) {
            e1[a] = corner[c1][a] - corner[c0][a];
            e2[a] = corner[c2][a] - corner[c0][a];
        }
        const float n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                            e1[0] * e2[1] - e1[1] * e2[0]};
        const float len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (float v : n) s.normals.push_back(v / len);
        for (float v : {0.7f, 0.6f, 0.5f}) s.albedo.push_back(v);
    }
    float r2 = 0;
    for (int a = 0; a < 3; ++a) {
        s.spheres.push_back(0.5f * (lo[a] + hi[a]));
        r2 += 0.25f * (hi[a] - lo[a]) * (hi[a] - lo[a]);
    }
    s.spheres.push_back(std::sqrt(r2) * 1.0001f);
    s.triangles += 12;
}

Scene make_scene() {
    Scene s;
    add_box(s, {-4, 0, -6}, {4, 5, 2}, true);
    add_box(s, {-0.5f, 0.5f, -3.5f}, {0.5f, 1.5f, -2.5f}, false);
    return s;
}

hvk_config make_config(uint32_t accel, uint32_t primary, uint32_t sampler, uint32_t denoise = HVK_DENOISE_NONE) {
    hvk_config c{};
    c.denoise = denoise;
    c.denoise_mu = 2.0f;
    c.width = 16;
    c.height = 12;
    c.spp = 3;
    c.accel = accel;
    c.primary = primary;
    c.seed = 7;
    c.skips = accel == HVK_ACCEL_BVH || accel == HVK_ACCEL_GRID ? HVK_SKIP_ENCLOSURE | HVK_SKIP_HORIZON : 0;
    c.bvh_node_fetch = HVK_FETCH_TEXEL;
    c.bvh_sah = HVK_BVH_SAH_LIGHT;
    c.sampler = sampler;
    const float eye[3] = {0, 2.6f, 1.6f}, target[3] = {0, 1.1f, -3}, up[3] = {0, 1, 0}, light[3] = {0.8f, 4.2f, -2};
    std::memcpy(c.eye, eye, sizeof eye);
    std::memcpy(c.target, target, sizeof target);
    std::memcpy(c.up, up, sizeof up);
    std::memcpy(c.light_center, light, sizeof light);
    c.fov_y_deg = 60;
    c.z_near = 0.01f;
    c.z_far = 60;
    c.light_radius = 0.35f;
    c.shadow_offset = 1e-3f;
    c.ambient = 0.15f;
    c.diffuse = 0.75f;
    c.specular = 0.25f;
    c.shininess = 32;
    return c;
}

int set_scene(hvk_context* ctx, const Scene& s, const uint32_t* ranges, uint32_t enclosure) {
    double ms = 0;
    return hvk_set_scene(ctx, s.positions.data(), s.normals.data(), s.albedo.data(), s.triangles, s.spheres.data(),
                         ranges, uint32_t(s.ranges.size() / 2), enclosure, &ms);
}

// The calls a caller can get wrong before a scene or a frame exists.
void out_of_order_calls(hvk_context* ctx) {
    hvk_config cfg = make_config(HVK_ACCEL_NONE, HVK_PRIMARY_RASTER, HVK_SAMPLER_VOLUME);
    hvk_frame_timing t{};
    std::vector<float> buf(16 * 12 * 4);
    expect(hvk_configure(ctx, &cfg, nullptr), HVK_ERROR_INVALID_ARGUMENT, "configure before set_scene");
    expect(hvk_render(ctx, 1, &t), HVK_ERROR_INVALID_ARGUMENT, "render before configure");
    expect(hvk_read_shadow(ctx, buf.data()), HVK_ERROR_INVALID_ARGUMENT, "read before render");
    expect(hvk_configure(ctx, nullptr, nullptr), HVK_ERROR_INVALID_ARGUMENT, "null config");
    expect(hvk_render(nullptr, 1, &t), HVK_ERROR_INVALID_ARGUMENT, "null context");
}

void bad_scenes(hvk_context* ctx, const Scene& s) {
    double ms = 0;
    expect(hvk_set_scene(ctx, nullptr, s.normals.data(), s.albedo.data(), s.triangles, s.spheres.data(),
                         s.ranges.data(), 2, 12, &ms),
           HVK_ERROR_INVALID_ARGUMENT, "null positions");
    const uint32_t gap[4] = {0, 12, 13, 11};
    expect(set_scene(ctx, s, gap, 12), HVK_ERROR_INVALID_ARGUMENT, "ranges with a gap");
    expect(set_scene(ctx, s, s.ranges.data(), 5), HVK_ERROR_INVALID_ARGUMENT, "enclosure not object 0");
    Scene nan = s;
    nan.positions[40] = std::nanf("");
    expect(set_scene(ctx, nan, nan.ranges.data(), 12), HVK_ERROR_INVALID_ARGUMENT, "NaN vertex");
    nan = s;
    nan.normals[7] = INFINITY;
    expect(set_scene(ctx, nan, nan.ranges.data(), 12), HVK_ERROR_INVALID_ARGUMENT, "Inf normal");
}

void refused_configurations(hvk_context* ctx, const hvk_device_info& info) {
    hvk_config c = make_config(HVK_ACCEL_BVH, HVK_PRIMARY_RASTER, HVK_SAMPLER_VOLUME);
    c.width = c.height = info.max_image_dimension_2d;  // images far past the device heap
    expect(hvk_configure(ctx, &c, nullptr), HVK_ERROR_UNSUPPORTED, "over-large resolution");
    c.width = info.max_image_dimension_2d + 1;
    c.height = 1;
    expect(hvk_configure(ctx, &c, nullptr), HVK_ERROR_UNSUPPORTED, "resolution past maxImageDimension2D");
    c = make_config(HVK_ACCEL_NONE, HVK_PRIMARY_RASTER, HVK_SAMPLER_VOLUME);
    c.fov_y_deg = std::nanf("");
    expect(hvk_configure(ctx, &c, nullptr), HVK_ERROR_INVALID_ARGUMENT, "NaN field of view");
    c = make_config(HVK_ACCEL_NONE, HVK_PRIMARY_RASTER, HVK_SAMPLER_VOLUME);
    c.ambient = -1;
    expect(hvk_configure(ctx, &c, nullptr), HVK_ERROR_INVALID_ARGUMENT, "negative ambient");
    c = make_config(HVK_ACCEL_BVH, HVK_PRIMARY_RASTER, HVK_SAMPLER_VOLUME);
    c.shadows = HVK_SHADOWS_MAP_PCF;
    c.map_size = HVK_MAP_MIN_SIZE - 1;
    c.map_taps = 8;
    expect(hvk_configure(ctx, &c, nullptr), HVK_ERROR_INVALID_ARGUMENT, "map size below the least");
    c.map_size = HVK_MAP_MIN_SIZE;
    c.map_taps = HVK_MAP_MAX_TAPS + 1;
    expect(hvk_configure(ctx, &c, nullptr), HVK_ERROR_INVALID_ARGUMENT, "map taps past the most");
    if (info.loop_iteration_cap != 0) {  // brute force certain to pass the driver's loop cap
        c = make_config(HVK_ACCEL_NONE, HVK_PRIMARY_RASTER, HVK_SAMPLER_VOLUME);
        c.spp = info.loop_iteration_cap / 24 + 1;
        expect(hvk_configure(ctx, &c, nullptr), HVK_ERROR_UNSUPPORTED, "past the loop cap");
    }
}

void bvh_inspection(const Scene& s) {
    hvk_bvh_info info{};
    const float light[4] = {0.8f, 4.2f, -2, 0.35f};
    expect(hvk_bvh_build(s.positions.data(), s.triangles, HVK_BVH_SAH_SURFACE, nullptr, nullptr, 0, nullptr, &info),
           HVK_OK, "bvh size");
    std::vector<float> nodes(size_t(info.node_count) * 16);
    std::vector<uint32_t> order(s.triangles);
    expect(hvk_bvh_build(s.positions.data(), s.triangles, HVK_BVH_SAH_SURFACE, nullptr, nodes.data(), 0, order.data(),
                         &info),
           HVK_ERROR_INVALID_ARGUMENT, "bvh node capacity too small");
    expect(hvk_bvh_build(s.positions.data(), s.triangles, HVK_BVH_SAH_SURFACE, nullptr, nodes.data(), info.node_count,
                         order.data(), &info),
           HVK_OK, "bvh build");
    expect(hvk_bvh_build(s.positions.data(), s.triangles, HVK_BVH_SAH_LIGHT, nullptr, nullptr, 0, nullptr, &info),
           HVK_ERROR_INVALID_ARGUMENT, "bvh light measure without a light");
    expect(hvk_bvh_build(s.positions.data(), s.triangles, HVK_BVH_SAH_COUNT, light, nullptr, 0, nullptr, &info),
           HVK_ERROR_INVALID_ARGUMENT, "bvh unknown measure");
    expect(hvk_bvh_build(s.positions.data(), s.triangles, HVK_BVH_SAH_LIGHT, light, nullptr, 0, nullptr, &info), HVK_OK,
           "bvh size, light measure");
    nodes.assign(size_t(info.node_count) * 16, 0.0f);
    expect(hvk_bvh_build(s.positions.data(), s.triangles, HVK_BVH_SAH_LIGHT, light, nodes.data(), info.node_count,
                         order.data(), &info),
           HVK_OK, "bvh build, light measure");
}

}  // namespace

int main(int argc, char** argv) {
    const int cycles = argc > 1 ? std::atoi(argv[1]) : 100;
    const Scene scene = make_scene();
    uint32_t count = 0;
    expect(hvk_list_devices(nullptr, 0, &count), HVK_OK, "list devices");
    expect(hvk_list_devices(nullptr, 0, nullptr), HVK_ERROR_INVALID_ARGUMENT, "list devices without count");
    expect(hvk_create(int32_t(count) + 5, 0, nullptr), HVK_ERROR_INVALID_ARGUMENT, "create without out");
    hvk_context* none = nullptr;
    expect(hvk_create(int32_t(count) + 5, 0, &none), HVK_ERROR_INVALID_ARGUMENT, "device index out of range");
    hvk_destroy(nullptr);
    bvh_inspection(scene);

    // The first shadow image of each configuration: every later cycle must reproduce it exactly.
    std::map<std::tuple<uint32_t, uint32_t, uint32_t, uint32_t>, std::vector<float>> first_shadow;
    const size_t pixels = 16 * 12;
    for (int i = 0; i < cycles; ++i) {
        const int validation = i % 10 == 0 ? 2 : 0;
        hvk_context* ctx = nullptr;
        expect(hvk_create(-1, validation, &ctx), HVK_OK, "create");
        hvk_device_info info{};
        expect(hvk_device_info_get(ctx, &info), HVK_OK, "device info");
        if (i % 4 == 0) out_of_order_calls(ctx);
        if (i % 4 == 1) bad_scenes(ctx, scene);
        expect(set_scene(ctx, scene, scene.ranges.data(), 12), HVK_OK, "set_scene");
        if (i % 4 == 2) refused_configurations(ctx, info);

        // Every structure built on the host in turn, so the BVH's and the grid's builds run under the
        // sanitizers (rayquery's structure is the driver's). A driver with a loop cap refuses the grid.
        constexpr uint32_t kAccels[] = {HVK_ACCEL_NONE, HVK_ACCEL_SPHERES, HVK_ACCEL_BVH, HVK_ACCEL_GRID};
        const uint32_t grid_or_bvh = info.loop_iteration_cap == 0 ? HVK_ACCEL_GRID : HVK_ACCEL_BVH;
        const uint32_t accel = kAccels[i % 4] == HVK_ACCEL_GRID ? grid_or_bvh : kAccels[i % 4];
        const uint32_t primary = uint32_t((i / 4) % 2), sampler = uint32_t((i / 8) % 3);
        const uint32_t denoise = uint32_t((i / 24) % HVK_DENOISE_COUNT);
        const hvk_config cfg = make_config(accel, primary, sampler, denoise);
        double pipeline_ms = 0;
        expect(hvk_configure(ctx, &cfg, &pipeline_ms), HVK_OK, "configure");
        std::array<hvk_frame_timing, 2> timings{};
        expect(hvk_render(ctx, 2, timings.data()), HVK_OK, "render");
        uint64_t tests = 0, rays = 0, cast = 0, truncated = 0;
        expect(hvk_count_tests(ctx, &tests, &rays, &cast, &truncated), HVK_OK, "count tests");
        std::vector<float> shadow(pixels), position(pixels * 4), normal(pixels * 4);
        std::vector<uint8_t> rgba(pixels * 4);
        expect(hvk_read_shadow(ctx, shadow.data()), HVK_OK, "read shadow");
        expect(hvk_read_gbuffer(ctx, position.data(), normal.data()), HVK_OK, "read gbuffer");
        expect(hvk_read_final(ctx, rgba.data()), HVK_OK, "read final");
        std::vector<float> raw(pixels), aux(pixels * 4);
        expect(hvk_read_raw_shadow(ctx, raw.data()), HVK_OK, "read raw shadow");
        expect(hvk_read_shadow_aux(ctx, aux.data()), denoise ? HVK_OK : HVK_ERROR_INVALID_ARGUMENT, "read shadow aux");
        hvk_scene_stats stats{};
        expect(hvk_scene_stats_get(ctx, &stats), HVK_OK, "scene stats");
        for (size_t p = 0; p < pixels; ++p)
            if (!(shadow[p] >= 0.0f && shadow[p] <= 1.0f) || !std::isfinite(position[4 * p])) {
                std::fprintf(stderr, "cycles: cycle %d: pixel %zu has shadow %g, position x %g\n", i, p, shadow[p],
                             position[4 * p]);
                return 1;
            }
        auto [it, fresh] = first_shadow.emplace(std::make_tuple(accel, primary, sampler, denoise), shadow);
        if (!fresh && it->second != shadow) {
            std::fprintf(stderr, "cycles: cycle %d: shadow image differs from the first run of its configuration\n", i);
            return 1;
        }
        if (truncated != 0 || rays == 0) {
            std::fprintf(stderr, "cycles: cycle %d: %llu rays, %llu truncated pixels\n", i, (unsigned long long)rays,
                         (unsigned long long)truncated);
            return 1;
        }
        if (i % 2 == 0) {  // a shadow-map frame of the same scene: hard, PCF or PCSS in turn
            hvk_config m = cfg;
            m.shadows = HVK_SHADOWS_MAP_HARD + uint32_t((i / 2) % 3);
            m.map_size = HVK_MAP_MIN_SIZE;
            m.map_taps = 8;
            if (m.denoise != HVK_DENOISE_NONE) {  // a denoiser filters rays, not a map: refused, then off
                expect(hvk_configure(ctx, &m, nullptr), HVK_ERROR_INVALID_ARGUMENT, "refuse a denoised shadow map");
                m.denoise = HVK_DENOISE_NONE;
            }
            expect(hvk_configure(ctx, &m, nullptr), HVK_OK, "configure a shadow map");
            expect(hvk_render(ctx, 2, timings.data()), HVK_OK, "render a shadow map");
            expect(hvk_count_tests(ctx, &tests, &rays, &cast, &truncated), HVK_OK, "count a shadow map's tests");
            expect(hvk_read_shadow(ctx, shadow.data()), HVK_OK, "read a shadow map's factor");
            for (size_t p = 0; p < pixels; ++p)
                if (!(shadow[p] >= 0.0f && shadow[p] <= 1.0f) || rays != 0) {
                    std::fprintf(stderr, "cycles: cycle %d: shadow map pixel %zu has factor %g, %llu rays\n", i, p,
                                 shadow[p], (unsigned long long)rays);
                    return 1;
                }
        }
        const uint32_t messages = hvk_validation_messages(ctx, nullptr, 0);
        hvk_destroy(ctx);
        if (messages != 0) {
            std::fprintf(stderr, "cycles: cycle %d: %u validation messages\n", i, messages);
            return 1;
        }
    }
    std::printf("cycles: %d create -> render -> destroy cycles, %d error paths, %zu configurations, all clean\n",
                cycles, g_error_paths, first_shadow.size());
    return 0;
}
