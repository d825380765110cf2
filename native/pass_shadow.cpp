#include "pass_shadow.hpp"

#include <vector>

#include "config.hpp"
#include "passes.hpp"
#include "pipelines.hpp"
#include "shaders.hpp"

namespace hvk {

namespace {
// Stratified sampling's grid: the most square STRATA_X x (spp / STRATA_X) that tiles spp exactly.
uint32_t strata_x(uint32_t spp) {
    uint32_t x = 1;
    for (uint32_t d = 1; d * d <= spp; ++d)
        if (spp % d == 0) x = d;
    return x;
}
}  // namespace

// A frame with a denoiser runs the variant that also writes the denoiser's inputs (shadow.comp,
// HVK_SHADOW_AUX); every other frame runs the plain pass, which compiles none of it.
ShadowPass::ShadowPass(const PassSetup& s)
    : ComputePass(spirv(s.cfg.denoise == HVK_DENOISE_NONE ? Shader::Shadow : Shader::ShadowAux, s.cfg.accel,
                        s.ctx.info().shader_float64 != 0),
                  s.cfg.denoise == HVK_DENOISE_NONE
                      ? std::vector<uint32_t>{HVK_BINDING_SHADOW, HVK_BINDING_TEST_COUNTS}
                      : std::vector<uint32_t>{HVK_BINDING_SHADOW, HVK_BINDING_TEST_COUNTS, HVK_BINDING_SHADOW_AUX},
                  s.cfg.width, s.cfg.height, shadow_group(s.cfg).x, shadow_group(s.cfg).y * shadow_group(s.cfg).rows),
      cfg_(s.cfg) {
    dispatch_strided_tiles();
}

std::vector<Output> ShadowPass::outputs() const {
    std::vector<Output> out = {{HVK_BINDING_SHADOW, "shadow", 4, VK_FORMAT_R32_SFLOAT,
                                VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT},
                               // written only by the counting variant
                               {HVK_BINDING_TEST_COUNTS, "test counts", 4 * HVK_COUNT_WORDS, VK_FORMAT_UNDEFINED,
                                VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT}};
    if (cfg_.denoise != HVK_DENOISE_NONE)
        out.push_back({HVK_BINDING_SHADOW_AUX, "shadow outputs for the denoiser", 16, VK_FORMAT_R32G32B32A32_SFLOAT,
                       VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT});
    return out;
}

std::vector<Specialization> ShadowPass::constants(bool count_tests) const {
    const ShadowGroup g = shadow_group(cfg_);
    return {{HVK_SPEC_SPP, cfg_.spp},
            {HVK_SPEC_COUNT_TESTS, count_tests ? 1u : 0u},
            {HVK_SPEC_SKIP_HORIZON, (cfg_.skips & HVK_SKIP_HORIZON) ? 1u : 0u},
            {HVK_SPEC_SKIP_LIT, (cfg_.skips & HVK_SKIP_LIT) ? 1u : 0u},
            {HVK_SPEC_NODE_FETCH, cfg_.bvh_node_fetch},
            {HVK_SPEC_GROUP_X, g.lanes_x},
            {HVK_SPEC_GROUP_Y, g.y},
            {HVK_SPEC_SAMPLER, cfg_.sampler},
            {HVK_SPEC_INTERSECT, cfg_.intersect},
            {HVK_SPEC_ORIGIN, cfg_.origin},
            {HVK_SPEC_STRATA_X, strata_x(cfg_.spp)},
            {HVK_SPEC_ADAPTIVE, cfg_.adaptive},
            {HVK_SPEC_SAMPLE_LANES, cfg_.sample_lanes},
            {HVK_SPEC_TRI_FETCH, cfg_.triangle_fetch},
            {HVK_SPEC_TRAVERSAL, cfg_.traversal},
            {HVK_SPEC_BUNDLE_CAPACITY, bundle_capacity(cfg_)},
            {HVK_SPEC_BUNDLE_ROWS, g.rows},
            {HVK_SPEC_BUNDLE_BOUND, cfg_.bundle_bound},
            {HVK_SPEC_ANY_HIT_WALK, cfg_.any_hit_walk},
            // Only the AAF denoiser needs the nearest blocker (the plain variant has no such constant).
            {HVK_SPEC_NEAREST_BLOCKER, cfg_.denoise == HVK_DENOISE_AAF ? 1u : 0u}};
}

void ShadowPass::create_pipeline(const PassSetup& s, const FrameOutputs&) {
    pipeline_ = make_compute_pipeline(s.ctx, pipeline_layout, code_, constants(false));
}

hvk_shadow_counts ShadowPass::count(const Context& ctx, const FrameOutputs& outputs) {
    if (!count_pipeline_) count_pipeline_ = make_compute_pipeline(ctx, pipeline_layout, code_, constants(true));
    ctx.run_once([&](VkCommandBuffer cmd) {
        // The last frame's passes (and any read-back) wrote what this reads and writes.
        VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
        b.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
        b.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT;
        vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                             VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &b, 0, nullptr, 0, nullptr);
        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, count_pipeline_);
        vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_layout, 0, 1, &set, 0, nullptr);
        vkCmdDispatch(cmd, groups_x_, groups_y_, 1);
    });
    const size_t pixels = size_t(cfg_.width) * cfg_.height;
    const Buffer& words_buffer = outputs.buffer(HVK_BINDING_TEST_COUNTS);
    std::vector<uint32_t> words(words_buffer.size / sizeof(uint32_t));
    read_buffer(ctx, words_buffer, words.data());
    std::vector<float> position(pixels * 4);
    read_image(ctx, outputs.image(HVK_BINDING_POSITION), position.data());
    hvk_shadow_counts c{};
    uint64_t surfaces = 0, answered = 0, stopped = 0;
    auto word = [&](uint32_t plane, size_t i) { return words[plane * pixels + i]; };
    for (size_t i = 0; i < pixels; ++i) {
        const uint32_t w = word(0, i);
        c.triangle_tests += w & HVK_COUNT_TESTS_MASK;
        stopped += (w & HVK_COUNT_STOPPED_BIT) != 0;
        answered += (w & HVK_COUNT_ANSWERED_BIT) != 0;  // by a skip, without rays
        c.truncated_pixels += (w & HVK_COUNT_TRUNCATED_BIT) != 0;
        surfaces += position[4 * i + 3] != 0.0f;
        c.bundle_pixels += (word(1, i) & HVK_COUNT_BUNDLE_MEMBER_BIT) != 0;
        c.fallback_pixels += (word(1, i) & HVK_COUNT_BUNDLE_FALLBACK_BIT) != 0;
        c.box_tests += word(2, i);
        c.shaft_box_tests += word(3, i);
        c.walk_box_tests += word(5, i);
        c.walk_slots += word(6, i);
        const uint32_t walk = word(4, i);
        if (!(walk & HVK_COUNT_WALK_BIT)) continue;
        c.walks++;
        if (walk & HVK_COUNT_WALK_OVERFLOW_BIT) {
            c.overflowed_walks++;
            continue;
        }
        const uint32_t listed = walk & HVK_COUNT_WALK_CANDIDATES_MASK;
        c.candidates += listed;
        uint32_t bin = 0;
        while (bin + 1 < HVK_BUNDLE_HISTOGRAM_BINS && listed >= (1u << bin)) ++bin;
        c.candidate_histogram[bin]++;
    }
    c.shadow_rays = surfaces * cfg_.spp;
    c.rays_cast = (surfaces - answered) * cfg_.spp - stopped * (cfg_.spp - cfg_.adaptive);
    return c;
}

std::unique_ptr<Pass> make_shadow_pass(const PassSetup& s) { return std::make_unique<ShadowPass>(s); }

}  // namespace hvk
