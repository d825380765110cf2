#include "renderer.hpp"

#include <chrono>

#include "backfaces.hpp"
#include "camera.hpp"
#include "check.hpp"
#include "config.hpp"
#include "enclosure.hpp"
#include "light_backfaces.hpp"
#include "passes.hpp"
#include "raster_geometry.hpp"

namespace hvk {

Renderer::~Renderer() { vkDeviceWaitIdle(ctx_.device()); }

double Renderer::set_scene(const float* positions, const float* normals, const float* albedo, uint32_t triangle_count,
                           const float* spheres, const uint32_t* ranges, uint32_t object_count,
                           uint32_t enclosure_triangles) {
    const auto t0 = std::chrono::steady_clock::now();
    HostScene host = prepare_scene(ctx_, positions, normals, albedo, triangle_count, spheres, ranges, object_count,
                                   enclosure_triangles);
    frame_.reset();  // a configuration refers to the old scene's buffers
    scene_ = upload_scene(ctx_, std::move(host));
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

Renderer::Plan Renderer::plan(const hvk_config& cfg) const {
    if (!scene_) fail(HVK_ERROR_INVALID_ARGUMENT, "configure before set_scene");
    check_config(cfg, ctx_.info());
    Plan p{enclosure_skip_exact(cfg, *scene_), backface_skip_exact(cfg, *scene_), nullptr, {}};
    if (cfg.shadows == HVK_SHADOWS_RAYS)
        check_loop_cap(cfg, *scene_, p.skip_enclosure, ctx_.info().loop_iteration_cap);
    else
        p.map = std::make_unique<MapPlan>(plan_map(cfg, *scene_, p.skip_enclosure));
    p.passes = frame_passes({ctx_, cfg, *scene_, p.map.get(), p.skip_backfaces});
    check_outputs_fit(ctx_, p.passes, cfg.width, cfg.height);  // an absurd resolution, before allocating
    return p;
}

void Renderer::check(const hvk_config& cfg) const { plan(cfg); }

double Renderer::configure(const hvk_config& cfg) {
    Plan p = plan(cfg);
    frame_.reset();
    if (cfg.accel == HVK_ACCEL_BVH) {
        BvhRecipe recipe{sah_measure(cfg)};
        if (light_backface_skip_exact(cfg, *scene_)) {
            recipe.light_backfaces = true;
            recipe.light = {cfg.light_center[0], cfg.light_center[1], cfg.light_center[2], cfg.light_radius};
        }
        ensure_bvh(ctx_, bvh_cache_, *scene_, recipe);
        ensure_bvh_nodes(ctx_, *scene_, {cfg.light_center[0], cfg.light_center[1], cfg.light_center[2]});
        if (cfg.bvh_node_fetch == HVK_FETCH_TEXEL && !scene_->bvh->node_texels_whole)
            fail(HVK_ERROR_UNSUPPORTED, "BVH of " + std::to_string(texel_count(scene_->bvh->nodes)) +
                                            " texels (nodes and threaded entries) exceeds maxTexelBufferElements " +
                                            std::to_string(ctx_.info().max_texel_buffer_elements) +
                                            "; read nodes from a storage buffer instead");
    }
    if (cfg.accel == HVK_ACCEL_GRID) {
        GridRecipe recipe;
        if (light_backface_skip_exact(cfg, *scene_)) {
            recipe.light_backfaces = true;
            recipe.light = {cfg.light_center[0], cfg.light_center[1], cfg.light_center[2], cfg.light_radius};
        }
        ensure_grid(ctx_, *scene_, recipe);
        if (!scene_->grid->record_texels_whole)
            fail(HVK_ERROR_UNSUPPORTED, "grid of " + std::to_string(texel_count(scene_->grid->records)) +
                                            " texels exceeds maxTexelBufferElements " +
                                            std::to_string(ctx_.info().max_texel_buffer_elements));
    }
    if (cfg.accel == HVK_ACCEL_RAYQUERY) ensure_ray_query(ctx_, bvh_cache_, *scene_, cfg.as_order);
    if (cfg.primary == HVK_PRIMARY_RASTER)
        ensure_raster_geometry(ctx_, *scene_, cfg, p.skip_backfaces, (cfg.skips & HVK_SKIP_OCCLUDED) != 0);
    if (cfg.shadows != HVK_SHADOWS_RAYS) ensure_map_vertices(ctx_, *scene_);
    if (cfg.triangle_fetch == HVK_FETCH_TEXEL && !ray_triangles(*scene_, cfg.accel).texels_whole)
        fail(HVK_ERROR_UNSUPPORTED, "the scene's triangles exceed maxTexelBufferElements " +
                                        std::to_string(ctx_.info().max_texel_buffer_elements) +
                                        "; read triangles from a storage buffer instead");
    const PassSetup setup{ctx_, cfg, *scene_, p.map.get(), p.skip_backfaces};
    auto frame =
        std::make_unique<Frame>(setup, std::move(p.passes), frame_params(cfg, *scene_, p.skip_enclosure, p.map.get()));
    const double pipeline_ms = frame->create(setup);
    frame_ = std::move(frame);
    skip_enclosure_ = p.skip_enclosure;
    skip_backfaces_ = p.skip_backfaces;
    skip_occluded_ = cfg.primary == HVK_PRIMARY_RASTER && scene_->raster.skip_occluded;
    skip_light_backfaces_ = (cfg.accel == HVK_ACCEL_BVH && scene_->bvh->recipe.light_backfaces) ||
                            (cfg.accel == HVK_ACCEL_GRID && scene_->grid->recipe.light_backfaces);
    map_ = std::move(p.map);
    return pipeline_ms;
}

void Renderer::render(uint32_t frames, hvk_frame_timing* timings) {
    if (!frame_) fail(HVK_ERROR_INVALID_ARGUMENT, "render before configure");
    frame_->render(frames, timings);
}

std::vector<std::string> Renderer::pass_names() const {
    if (!frame_) fail(HVK_ERROR_INVALID_ARGUMENT, "no frame configured");
    return frame_->pass_names();
}

const Frame& Renderer::rendered_frame() const {
    if (!frame_ || !frame_->rendered()) fail(HVK_ERROR_INVALID_ARGUMENT, "no frame rendered yet");
    return *frame_;
}

hvk_shadow_counts Renderer::count_tests() {
    const Frame& f = rendered_frame();
    ShadowPass* rays = f.ray_shadow_pass();
    return rays != nullptr ? rays->count(ctx_, f.outputs()) : hvk_shadow_counts{};  // a shadow map casts no rays
}

void Renderer::read_image(uint32_t id, void* out) const {
    const FrameOutputs& outputs = rendered_frame().outputs();
    if (id == HVK_BINDING_SHADOW_AUX && !outputs.has_image(id))
        fail(HVK_ERROR_INVALID_ARGUMENT, "the shadow pass writes its outputs for a denoiser only when one is on");
    hvk::read_image(ctx_, outputs.image(id), out);
}

void Renderer::read_shadow(float* out, bool raw) const {
    const bool denoised = !raw && rendered_frame().outputs().has_image(HVK_BINDING_DENOISED);
    read_image(denoised ? HVK_BINDING_DENOISED : HVK_BINDING_SHADOW, out);
}

hvk_scene_stats Renderer::scene_stats() const {
    hvk_scene_stats out{};
    if (scene_) {
        out.enclosure_triangles = scene_->enclosure_triangles;
        if (scene_->bvh) {
            const BvhStats& b = scene_->bvh->stats;
            out.bvh_build_ms = b.build_ms;
            out.bvh_nodes = b.nodes;
            out.bvh_leaves = b.leaves;
            out.bvh_depth = b.depth;
            out.bvh_bytes = b.bytes;
            out.bvh_reused = scene_->bvh->reused ? 1u : 0u;
            out.bvh_light_backfaces = b.light_backfaces;
        }
        if (scene_->grid) {
            const GridStats& g = scene_->grid->stats;
            out.grid_build_ms = g.build_ms;
            out.grid_cells = g.cells;
            out.grid_references = g.references;
            out.grid_bytes = g.bytes;
            out.grid_light_backfaces = g.light_backfaces;
        }
        if (scene_->ray_query) {
            out.as_build_ms = scene_->ray_query->build_ms;
            out.as_bytes = scene_->ray_query->bottom.bytes() + scene_->ray_query->top.bytes();
        }
    }
    out.enclosure_skip_applied = frame_ && skip_enclosure_ ? 1u : 0u;
    out.backface_skip_applied = frame_ && skip_backfaces_ ? 1u : 0u;
    out.occluded_objects = frame_ && skip_occluded_ ? scene_->raster.occluded_objects : 0u;
    out.occluded_skip_applied = frame_ && skip_occluded_ ? 1u : 0u;
    out.light_backface_skip_applied = frame_ && skip_light_backfaces_ ? 1u : 0u;
    if (frame_ && map_) {
        out.map_faces_skipped = map_->faces_skipped;
        out.map_triangles = map_->triangles;
        out.map_compare_linear = ctx_.info().depth_compare_linear;
    }
    out.device_bytes = ctx_.allocated_bytes();
    out.device_peak_bytes = ctx_.peak_bytes();
    return out;
}

}  // namespace hvk
