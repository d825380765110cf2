#include "frame.hpp"

#include <algorithm>
#include <chrono>
#include <cstring>

#include "check.hpp"
#include "passes.hpp"
#include "pipelines.hpp"
#include "scene.hpp"

namespace hvk {

std::vector<std::unique_ptr<Pass>> frame_passes(const PassSetup& s) {
    std::vector<std::unique_ptr<Pass>> passes;
    passes.push_back(s.cfg.primary == HVK_PRIMARY_RASTER ? make_raster_pass(s) : make_primary_pass(s));
    if (s.cfg.shadows == HVK_SHADOWS_RAYS) {
        passes.push_back(make_shadow_pass(s));
        if (s.cfg.denoise != HVK_DENOISE_NONE) passes.push_back(make_denoise_pass(s));
    } else {  // only a shadow-map frame has the map; its lookup is this frame's shadow pass
        passes.push_back(make_map_pass(s));
        passes.push_back(make_map_lookup_pass(s));
    }
    passes.push_back(make_composite_pass(s));
    return passes;
}

namespace {
double ms_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

bool is_depth(VkFormat format) { return format == kDepthFormat; }

bool contains(const std::vector<uint32_t>& v, uint32_t x) { return std::find(v.begin(), v.end(), x) != v.end(); }
bool overlap(const std::vector<uint32_t>& a, const std::vector<uint32_t>& b) {
    return std::any_of(a.begin(), a.end(), [&](uint32_t x) { return contains(b, x); });
}

void memory_barrier(VkCommandBuffer cmd, VkPipelineStageFlags src_stage, VkAccessFlags src_access,
                    VkPipelineStageFlags dst_stage, VkAccessFlags dst_access) {
    VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    b.srcAccessMask = src_access;
    b.dstAccessMask = dst_access;
    vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 1, &b, 0, nullptr, 0, nullptr);
}

// The barrier pass k needs before it runs, from what the passes before it wrote and read:
// - read after write: pass k binds something an earlier pass wrote; that pass's writes are made
//   visible to pass k's reads (and writes, where pass k writes it again);
// - write after read: pass k writes something an earlier pass read; that pass's reads finish first.
// Returns false when pass k depends on no earlier pass.
bool barrier_before(VkCommandBuffer cmd, const std::vector<std::unique_ptr<Pass>>& passes, size_t k) {
    const Pass& next = *passes[k];
    const std::vector<uint32_t> next_binds = next.bindings(), next_writes = next.writes();
    VkPipelineStageFlags src_stage = 0;
    VkAccessFlags src_access = 0, dst_access = 0;
    for (size_t j = 0; j < k; ++j) {
        const Pass& earlier = *passes[j];
        const std::vector<uint32_t> writes = earlier.writes(), binds = earlier.bindings();
        if (overlap(writes, next_binds) || overlap(writes, next_writes)) {
            src_stage |= earlier.pipeline_stages();
            src_access |= earlier.write_access();
            dst_access |= VK_ACCESS_SHADER_READ_BIT | (overlap(writes, next_writes) ? next.write_access() : 0);
        }
        if (overlap(binds, next_writes)) src_stage |= earlier.pipeline_stages();
    }
    if (src_stage == 0) return false;
    memory_barrier(cmd, src_stage, src_access, next.pipeline_stages(), dst_access);
    return true;
}

// Every new colour image to GENERAL, the layout the passes keep them in (a read-back moves one to
// TRANSFER_SRC_OPTIMAL and back; depth lives in DEPTH_STENCIL_ATTACHMENT_OPTIMAL, set by the
// render pass).
void to_general_layout(VkCommandBuffer cmd, const FrameOutputs& outputs) {
    std::vector<VkImageMemoryBarrier> barriers;
    for (const auto& [id, img] : outputs.images) {
        if (is_depth(img.format)) continue;
        VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
        b.srcAccessMask = 0;
        b.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT |
                          VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT;
        b.oldLayout = VK_IMAGE_LAYOUT_UNDEFINED;
        b.newLayout = VK_IMAGE_LAYOUT_GENERAL;
        b.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        b.image = img.image;
        b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
        barriers.push_back(b);
    }
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, 0, 0, nullptr, 0,
                         nullptr, static_cast<uint32_t>(barriers.size()), barriers.data());
}

// What the scene provides to the passes that bind it: triangles (in BVH leaf order with a BVH,
// in grid order with a grid), objects, shading records, the BVH's nodes, the grid's records or the
// driver's structure, and the structure's ids.
void bind_scene(const SceneBuffers& scene, uint32_t accel, Resources& r) {
    const bool bvh = accel == HVK_ACCEL_BVH, grid = accel == HVK_ACCEL_GRID;
    const RayTriangles triangles = ray_triangles(scene, accel);
    r.buffer(HVK_BINDING_TRIANGLES, triangles.buffer);
    r.texels(HVK_BINDING_TRI_TEXELS, triangles.texels);
    r.buffer(HVK_BINDING_OBJECTS, scene.objects.buffer);
    r.buffer(HVK_BINDING_TRI_SHADING, scene.tri_shading.buffer);
    if (bvh) {
        r.buffer(HVK_BINDING_BVH_NODES, scene.bvh->nodes.buffer);
        r.buffer(HVK_BINDING_BVH_IDS, scene.bvh->ids.buffer);
        r.texels(HVK_BINDING_BVH_TEXELS, scene.bvh->node_texels);
    }
    if (grid) {
        r.buffer(HVK_BINDING_BVH_IDS, scene.grid->ids.buffer);
        r.texels(HVK_BINDING_GRID_TEXELS, scene.grid->record_texels);
    }
    if (accel == HVK_ACCEL_RAYQUERY) {
        r.accel(HVK_BINDING_TLAS, scene.ray_query->top.get());
        r.buffer(HVK_BINDING_BVH_IDS, scene.ray_query->ids.buffer);
    }
}
}  // namespace

uint64_t output_bytes(const std::vector<std::unique_ptr<Pass>>& passes, uint32_t width, uint32_t height) {
    uint64_t bytes = 0;
    for (const auto& p : passes)
        for (const Output& o : p->outputs())
            bytes += o.size == 0 ? uint64_t(o.bytes_per_pixel) * width * height
                                 : uint64_t(o.bytes_per_pixel) * o.size * o.size * o.layers;
    return bytes;
}

void check_outputs_fit(const Context& ctx, const std::vector<std::unique_ptr<Pass>>& passes, uint32_t width,
                       uint32_t height) {
    const uint64_t bytes = output_bytes(passes, width, height);
    const uint64_t heap = ctx.info().device_local_heap_bytes;
    if (heap != 0 && bytes > heap)
        fail(HVK_ERROR_UNSUPPORTED, "resolution " + std::to_string(width) + "x" + std::to_string(height) + " needs " +
                                        std::to_string(bytes >> 20) + " MiB of images, above the " +
                                        std::to_string(heap >> 20) + " MiB device heap");
    for (const auto& p : passes)
        for (const Output& o : p->outputs())
            if (o.format != VK_FORMAT_UNDEFINED) {
                if (o.size == 0)
                    check_image_fits(ctx, width, height, o.format, o.bytes_per_pixel, o.usage, o.name);
                else
                    check_image_fits(ctx, o.size, o.size * o.layers, o.format, o.bytes_per_pixel, o.usage, o.name);
            }
}

Frame::Frame(const PassSetup& s, std::vector<std::unique_ptr<Pass>> passes, const FrameParams& params)
    : ctx_(s.ctx), width_(s.cfg.width), height_(s.cfg.height), passes_(std::move(passes)) {
    // 1. The passes' per-pixel outputs, and the frame's parameters.
    for (const auto& p : passes_)
        for (const Output& o : p->outputs()) {
            if (o.format == VK_FORMAT_UNDEFINED) {
                outputs_.buffers.emplace(
                    o.id, make_buffer(ctx_, VkDeviceSize(width_) * height_ * o.bytes_per_pixel, o.usage, false));
            } else {
                const uint32_t w = o.size == 0 ? width_ : o.size, h = o.size == 0 ? height_ : o.size;
                const VkImageAspectFlags aspect =
                    is_depth(o.format) ? VK_IMAGE_ASPECT_DEPTH_BIT : VK_IMAGE_ASPECT_COLOR_BIT;
                outputs_.images.emplace(o.id,
                                        make_image(ctx_, w, h, o.format, o.bytes_per_pixel, o.usage, aspect, o.layers));
            }
        }
    ctx_.run_once([&](VkCommandBuffer cmd) { to_general_layout(cmd, outputs_); });
    params_ = make_buffer(ctx_, sizeof(FrameParams), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, true);
    std::memcpy(params_.mapped, &params, sizeof params);

    // 2. What each binding number is bound to in this frame.
    resources_.buffer(HVK_BINDING_FRAME, params_.buffer);
    bind_scene(s.scene, s.cfg.accel, resources_);
    // A depth image a later pass binds is sampled, in the layout its writer leaves it in.
    for (const auto& [id, img] : outputs_.images)
        if (id < HVK_BINDING_COUNT)
            resources_.image(
                id, img.view,
                is_depth(img.format) ? VK_IMAGE_LAYOUT_DEPTH_STENCIL_READ_ONLY_OPTIMAL : VK_IMAGE_LAYOUT_GENERAL);
    for (const auto& [id, buf] : outputs_.buffers) resources_.buffer(id, buf.buffer);
    for (const auto& p : passes_) p->bind(resources_);

    // 3. One descriptor pool for the frame; each pass's set holds exactly its shaders' bindings.
    std::vector<std::vector<uint32_t>> sets;
    for (const auto& p : passes_) sets.push_back(p->bindings());
    const std::vector<VkDescriptorPoolSize> sizes = pool_sizes(sets);
    VkDescriptorPoolCreateInfo pool_info{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    pool_info.maxSets = static_cast<uint32_t>(passes_.size());
    pool_info.poolSizeCount = static_cast<uint32_t>(sizes.size());
    pool_info.pPoolSizes = sizes.data();
    VkDescriptorPool pool = VK_NULL_HANDLE;
    VK_CHECK(vkCreateDescriptorPool(ctx_.device(), &pool_info, nullptr, &pool));
    pool_ = UniqueDescriptorPool(ctx_.device(), pool);
    for (const auto& p : passes_) {
        p->set_layout = make_set_layout(ctx_, p->bindings(), p->shader_stages());
        p->pipeline_layout = make_pipeline_layout(ctx_, p->set_layout);
        VkDescriptorSetLayout layout = p->set_layout;
        VkDescriptorSetAllocateInfo alloc{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
        alloc.descriptorPool = pool_;
        alloc.descriptorSetCount = 1;
        alloc.pSetLayouts = &layout;
        VK_CHECK(vkAllocateDescriptorSets(ctx_.device(), &alloc, &p->set));
        resources_.write(ctx_.device(), p->set, p->bindings(), p->name());
    }

    VkQueryPoolCreateInfo query{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
    query.queryType = VK_QUERY_TYPE_TIMESTAMP;
    query.queryCount = static_cast<uint32_t>(passes_.size()) + 1;
    VkQueryPool query_pool = VK_NULL_HANDLE;
    VK_CHECK(vkCreateQueryPool(ctx_.device(), &query, nullptr, &query_pool));
    timestamps_ = UniqueQueryPool(ctx_.device(), query_pool);
    VkFenceCreateInfo fence_info{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    VkFence fence = VK_NULL_HANDLE;
    VK_CHECK(vkCreateFence(ctx_.device(), &fence_info, nullptr, &fence));
    fence_ = UniqueFence(ctx_.device(), fence);
}

Frame::~Frame() {
    if (cmd_ != VK_NULL_HANDLE) vkFreeCommandBuffers(ctx_.device(), ctx_.command_pool(), 1, &cmd_);
}

double Frame::create(const PassSetup& s) {
    const auto t0 = std::chrono::steady_clock::now();
    for (const auto& p : passes_) p->create_pipeline(s, outputs_);
    const double pipeline_ms = ms_since(t0);
    VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    alloc.commandPool = ctx_.command_pool();
    alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    alloc.commandBufferCount = 1;
    VK_CHECK(vkAllocateCommandBuffers(ctx_.device(), &alloc, &cmd_));
    record();
    return pipeline_ms;
}

void Frame::record() {
    VkCommandBuffer cmd = cmd_;
    VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    VK_CHECK(vkBeginCommandBuffer(cmd, &begin));
    const uint32_t stamps = static_cast<uint32_t>(passes_.size()) + 1;
    vkCmdResetQueryPool(cmd, timestamps_, 0, stamps);
    // The previous frame (or a read-back, or the counting pass) may still be reading or writing
    // what this frame writes: order all of it before this frame's first pass.
    memory_barrier(cmd,
                   VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT |
                       VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
                   VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT,
                   VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
                   VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT);
    vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, timestamps_, 0);
    for (size_t k = 0; k < passes_.size(); ++k) {
        barrier_before(cmd, passes_, k);
        passes_[k]->record(cmd);
        vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, timestamps_, static_cast<uint32_t>(k) + 1);
    }
    VK_CHECK(vkEndCommandBuffer(cmd));
}

void Frame::render(uint32_t frames, hvk_frame_timing* timings) {
    const uint32_t valid_bits = ctx_.info().timestamp_valid_bits;
    const uint64_t mask = valid_bits >= 64 ? ~0ull : ((1ull << valid_bits) - 1);
    const double ns = ctx_.info().timestamp_period_ns;
    const uint32_t stamps = static_cast<uint32_t>(passes_.size()) + 1;
    VkFence fence = fence_;
    for (uint32_t i = 0; i < frames; ++i) {
        VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
        submit.commandBufferCount = 1;
        submit.pCommandBuffers = &cmd_;
        VK_CHECK(vkResetFences(ctx_.device(), 1, &fence));
        const auto t0 = std::chrono::steady_clock::now();
        VK_CHECK(vkQueueSubmit(ctx_.queue(), 1, &submit, fence));
        VK_CHECK(vkWaitForFences(ctx_.device(), 1, &fence, VK_TRUE, UINT64_MAX));
        const double wall = ms_since(t0);
        rendered_ = true;
        std::vector<uint64_t> t(stamps);
        VK_CHECK(vkGetQueryPoolResults(ctx_.device(), timestamps_, 0, stamps, t.size() * sizeof(uint64_t), t.data(),
                                       sizeof(uint64_t), VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT));
        auto span_ms = [&](uint32_t a, uint32_t b) { return double((t[b] - t[a]) & mask) * ns * 1e-6; };
        if (timings == nullptr) continue;
        hvk_frame_timing& out = timings[i];
        out = {};
        for (uint32_t k = 0; k + 1 < stamps; ++k) out.pass_ms[k] = span_ms(k, k + 1);
        out.gpu_ms = span_ms(0, stamps - 1);
        out.wall_ms = wall;
    }
}

std::vector<std::string> Frame::pass_names() const {
    std::vector<std::string> names;
    for (const auto& p : passes_) names.emplace_back(p->name());
    return names;
}

ShadowPass* Frame::ray_shadow_pass() const {
    for (const auto& p : passes_)
        if (auto* shadow = dynamic_cast<ShadowPass*>(p.get())) return shadow;
    return nullptr;
}

}  // namespace hvk
