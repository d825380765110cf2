// The C API: every entry point catches everything, so no C++ exception crosses the boundary;
// failures become a status code plus hvk_last_error() text.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "bvh.hpp"
#include "bvh_thread.hpp"
#include "check.hpp"
#include "context.hpp"
#include "hybridvk.h"
#include "renderer.hpp"

struct hvk_context {
    hvk::Context context;
    hvk::Renderer renderer;
    hvk_context(int32_t device_index, int32_t validation) : context(device_index, validation), renderer(context) {}
};

namespace {
thread_local std::string g_last_error;

template <typename F>
int guarded(F&& body) {
    try {
        body();
        g_last_error.clear();
        return HVK_OK;
    } catch (const hvk::Error& e) {
        g_last_error = e.what();
        return e.status;
    } catch (const std::bad_alloc&) {
        g_last_error = "host out of memory";
        return HVK_ERROR_OUT_OF_MEMORY;
    } catch (const std::exception& e) {
        g_last_error = e.what();
        return HVK_ERROR_VULKAN;
    } catch (...) {
        g_last_error = "unknown native error";
        return HVK_ERROR_VULKAN;
    }
}

void need(const void* p, const char* what) {
    if (p == nullptr) hvk::fail(HVK_ERROR_INVALID_ARGUMENT, std::string(what) + " is null");
}
}  // namespace

extern "C" {

const char* hvk_last_error(void) { return g_last_error.c_str(); }

void hvk_abi_get(hvk_abi* out) {
    if (out == nullptr) return;
    *out = {HVK_ABI_VERSION,      sizeof(hvk_device_info),  sizeof(hvk_config),       sizeof(hvk_scene_stats),
            sizeof(hvk_bvh_info), sizeof(hvk_frame_timing), sizeof(hvk_shadow_counts)};
}

int hvk_list_devices(hvk_device_info* out, uint32_t capacity, uint32_t* count) {
    return guarded([&] {
        need(count, "count");
        hvk::Instance instance(0);
        const auto devices = instance.physical_devices();
        *count = static_cast<uint32_t>(devices.size());
        for (uint32_t i = 0; out != nullptr && i < capacity && i < devices.size(); ++i)
            out[i] = hvk::describe(devices[i]);
    });
}

int hvk_create(int32_t device_index, int32_t validation, hvk_context** out) {
    return guarded([&] {
        need(out, "out");
        *out = nullptr;
        *out = new hvk_context(device_index, validation);
    });
}

void hvk_destroy(hvk_context* ctx) { delete ctx; }

int hvk_device_info_get(hvk_context* ctx, hvk_device_info* out) {
    return guarded([&] {
        need(ctx, "context");
        need(out, "out");
        *out = ctx->context.info();
    });
}

uint32_t hvk_validation_messages(hvk_context* ctx, char* first, size_t capacity) {
    if (ctx == nullptr) return 0;
    const uint32_t n = ctx->context.instance().message_count();
    if (first != nullptr && capacity > 0) {
        const std::string text = ctx->context.instance().first_message();
        std::snprintf(first, capacity, "%s", text.c_str());
    }
    return n;
}

int hvk_set_scene(hvk_context* ctx, const float* positions, const float* normals, const float* albedo,
                  uint32_t triangle_count, const float* spheres, const uint32_t* ranges, uint32_t object_count,
                  uint32_t enclosure_triangles, double* upload_ms) {
    return guarded([&] {
        need(ctx, "context");
        const double ms = ctx->renderer.set_scene(positions, normals, albedo, triangle_count, spheres, ranges,
                                                  object_count, enclosure_triangles);
        if (upload_ms != nullptr) *upload_ms = ms;
    });
}

int hvk_scene_stats_get(hvk_context* ctx, hvk_scene_stats* out) {
    return guarded([&] {
        need(ctx, "context");
        need(out, "out");
        *out = ctx->renderer.scene_stats();
    });
}

int hvk_bvh_build(const float* positions, uint32_t count, uint32_t sah, const float* light, float* nodes,
                  uint32_t node_capacity, uint32_t* order, hvk_bvh_info* info) {
    return guarded([&] {
        need(positions, "positions");
        need(info, "info");
        if (sah >= HVK_BVH_SAH_COUNT) hvk::fail(HVK_ERROR_INVALID_ARGUMENT, "unknown bvh_sah " + std::to_string(sah));
        hvk::SahMeasure measure;
        if (sah == HVK_BVH_SAH_LIGHT) {
            need(light, "light");
            measure = {sah, {light[0], light[1], light[2], light[3]}};
        }
        const hvk::Bvh bvh = hvk::build_bvh(hvk::shadow_triangles(positions, count), 0, count, measure);
        *info = {uint32_t(bvh.nodes.size()), bvh.stats.leaves,           bvh.stats.depth,
                 hvk::kBvhMaxDepth,          uint32_t(bvh.order.size()), bvh.stats.build_ms};
        if (nodes != nullptr) {
            if (node_capacity < bvh.nodes.size())
                hvk::fail(HVK_ERROR_INVALID_ARGUMENT, "node capacity " + std::to_string(node_capacity) + " < " +
                                                          std::to_string(bvh.nodes.size()) + " nodes");
            std::memcpy(nodes, bvh.nodes.data(), bvh.nodes.size() * sizeof(hvk::BvhNode));
        }
        if (order != nullptr) std::memcpy(order, bvh.order.data(), bvh.order.size() * sizeof(uint32_t));
    });
}

int hvk_bvh_thread(float* nodes, uint32_t node_count, const float* light, float* entries, uint32_t capacity,
                   uint32_t* entry_count) {
    return guarded([&] {
        need(nodes, "nodes");
        need(light, "light");
        need(entry_count, "entry_count");
        std::vector<hvk::BvhNode> tree(node_count);
        std::memcpy(tree.data(), nodes, tree.size() * sizeof(hvk::BvhNode));
        const std::vector<hvk::BvhThreadEntry> threaded = hvk::thread_bvh(tree, {light[0], light[1], light[2]});
        *entry_count = uint32_t(threaded.size());
        if (entries == nullptr) return;
        if (capacity < threaded.size())
            hvk::fail(HVK_ERROR_INVALID_ARGUMENT, "entry capacity " + std::to_string(capacity) + " < " +
                                                      std::to_string(threaded.size()) + " entries");
        std::memcpy(entries, threaded.data(), threaded.size() * sizeof(hvk::BvhThreadEntry));
        std::memcpy(nodes, tree.data(), tree.size() * sizeof(hvk::BvhNode));
    });
}

int hvk_check_config(hvk_context* ctx, const hvk_config* cfg) {
    return guarded([&] {
        need(ctx, "context");
        need(cfg, "config");
        ctx->renderer.check(*cfg);
    });
}

int hvk_configure(hvk_context* ctx, const hvk_config* cfg, double* pipeline_ms) {
    return guarded([&] {
        need(ctx, "context");
        need(cfg, "config");
        const double ms = ctx->renderer.configure(*cfg);
        if (pipeline_ms != nullptr) *pipeline_ms = ms;
    });
}

int hvk_frame_passes(hvk_context* ctx, char* names, uint32_t capacity, uint32_t* count) {
    return guarded([&] {
        need(ctx, "context");
        need(count, "count");
        const std::vector<std::string> passes = ctx->renderer.pass_names();
        *count = static_cast<uint32_t>(passes.size());
        for (uint32_t i = 0; names != nullptr && i < capacity && i < passes.size(); ++i)
            std::snprintf(names + size_t(i) * HVK_PASS_NAME_BYTES, HVK_PASS_NAME_BYTES, "%s", passes[i].c_str());
    });
}

int hvk_render(hvk_context* ctx, uint32_t frames, hvk_frame_timing* timings) {
    return guarded([&] {
        need(ctx, "context");
        ctx->renderer.render(frames, timings);
    });
}

int hvk_count_tests(hvk_context* ctx, uint64_t* triangle_tests, uint64_t* shadow_rays, uint64_t* rays_cast,
                    uint64_t* truncated_pixels) {
    return guarded([&] {
        need(ctx, "context");
        need(triangle_tests, "triangle_tests");
        need(shadow_rays, "shadow_rays");
        need(rays_cast, "rays_cast");
        need(truncated_pixels, "truncated_pixels");
        const hvk_shadow_counts c = ctx->renderer.count_tests();
        *triangle_tests = c.triangle_tests;
        *shadow_rays = c.shadow_rays;
        *rays_cast = c.rays_cast;
        *truncated_pixels = c.truncated_pixels;
    });
}

int hvk_count_shadow(hvk_context* ctx, hvk_shadow_counts* out) {
    return guarded([&] {
        need(ctx, "context");
        need(out, "out");
        *out = ctx->renderer.count_tests();
    });
}

int hvk_read_shadow(hvk_context* ctx, float* shadow) {
    return guarded([&] {
        need(ctx, "context");
        need(shadow, "shadow");
        ctx->renderer.read_shadow(shadow, false);
    });
}

int hvk_read_raw_shadow(hvk_context* ctx, float* shadow) {
    return guarded([&] {
        need(ctx, "context");
        need(shadow, "shadow");
        ctx->renderer.read_shadow(shadow, true);
    });
}

int hvk_read_shadow_aux(hvk_context* ctx, float* aux) {
    return guarded([&] {
        need(ctx, "context");
        need(aux, "aux");
        ctx->renderer.read_image(HVK_BINDING_SHADOW_AUX, aux);
    });
}

int hvk_read_gbuffer(hvk_context* ctx, float* position, float* normal) {
    return guarded([&] {
        need(ctx, "context");
        need(position, "position");
        need(normal, "normal");
        ctx->renderer.read_image(HVK_BINDING_POSITION, position);
        ctx->renderer.read_image(HVK_BINDING_NORMAL, normal);
    });
}

int hvk_read_shading(hvk_context* ctx, float* phong, float* ambient) {
    return guarded([&] {
        need(ctx, "context");
        need(phong, "phong");
        need(ambient, "ambient");
        ctx->renderer.read_image(HVK_BINDING_PHONG, phong);
        ctx->renderer.read_image(HVK_BINDING_AMBIENT, ambient);
    });
}

int hvk_read_final(hvk_context* ctx, uint8_t* rgba) {
    return guarded([&] {
        need(ctx, "context");
        need(rgba, "rgba");
        ctx->renderer.read_image(HVK_BINDING_FINAL, rgba);
    });
}

}  // extern "C"
