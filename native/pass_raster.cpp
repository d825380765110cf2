// The raster pass: the scene's triangles drawn into the G-buffer (raster.vert, raster.frag).
#include <algorithm>
#include <array>
#include <iterator>
#include <numeric>

#include "check.hpp"
#include "pass_gbuffer.hpp"
#include "passes.hpp"
#include "pipelines.hpp"
#include "scene.hpp"
#include "shaders.hpp"

namespace hvk {

std::vector<Output> gbuffer_outputs(VkImageUsageFlags extra_usage) {
    const VkImageUsageFlags usage = VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT | extra_usage;
    return {{HVK_BINDING_POSITION, "position", 16, kGBufferFormat, usage},
            {HVK_BINDING_NORMAL, "normal", 16, kGBufferFormat, usage},
            {HVK_BINDING_PHONG, "Phong", 16, kGBufferFormat, usage},
            {HVK_BINDING_AMBIENT, "ambient", 16, kGBufferFormat, usage}};
}

namespace {
// One draw of the pass: a run of the index buffer, with or without back faces culled.
struct Draw {
    uint32_t first, count;
    bool cull;
};

// HVK_RASTER_ORDER_NEAR_FIRST: the objects by the distance of their bounding sphere's centre from
// the eye, nearest first, the enclosure (object 0, seen from inside: behind everything) last. Drawn
// near to far, a surface hidden behind one drawn before it fails the depth test before its
// fragment is shaded, so fragment work falls from every layer of the depth complexity towards one
// (the classic front-to-back sort for early depth rejection). Ties keep the scene's order.
std::vector<uint32_t> near_first(const SceneBuffers& scene, const float eye[3]) {
    const uint32_t enclosure = scene.enclosure_triangles > 0 ? 1u : 0u;
    std::vector<uint32_t> order(scene.object_count - enclosure);
    std::iota(order.begin(), order.end(), enclosure);
    std::vector<double> dist2(scene.object_count);
    for (uint32_t k : order) {
        const Vec4& c = scene.host_objects[k].sphere;
        const double d[3] = {double(c.x) - eye[0], double(c.y) - eye[1], double(c.z) - eye[2]};
        dist2[k] = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    }
    std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return dist2[a] < dist2[b]; });
    if (enclosure) order.push_back(0);
    return order;
}

class RasterPass : public Pass {
 public:
    explicit RasterPass(const PassSetup& s)
        : width_(s.cfg.width), height_(s.cfg.height), vertices_(s.scene.vertices.buffer) {
        const uint32_t index_count = s.scene.triangle_count * 3;
        // With the back-face skip, the enclosure (object 0) is drawn whole and the proven closed
        // meshes after it with their back faces culled; without it, everything is drawn whole.
        const uint32_t culled_from = s.skip_backfaces ? s.scene.enclosure_triangles * 3 : index_count;
        if (s.cfg.raster_order == HVK_RASTER_ORDER_NEAR_FIRST) {
            std::vector<uint32_t> indices;  // the corners of each object in turn, as their vertex records
            indices.reserve(index_count);
            for (uint32_t o : near_first(s.scene, s.cfg.eye)) {
                const UVec4& range = s.scene.host_objects[o].range;
                for (uint32_t v = 3 * range.x; v < 3 * (range.x + range.y); ++v)
                    indices.push_back(s.scene.host_corner_vertex[v]);
            }
            ordered_indices_ = make_uploaded_buffer(s.ctx, indices.data(), indices.size() * sizeof(uint32_t),
                                                    VK_BUFFER_USAGE_INDEX_BUFFER_BIT);
            indices_ = ordered_indices_.buffer;
            // the enclosure, if any, is last: the meshes before it culled, it drawn whole
            const uint32_t meshes = index_count - culled_from;
            draws_ = {{{0, meshes, true}, {meshes, culled_from, false}}};
        } else {
            indices_ = s.scene.corner_indices.buffer;
            draws_ = {{{0, culled_from, false}, {culled_from, index_count - culled_from, true}}};
        }
        bindings_ = declared_bindings(spirv(Shader::RasterVert));
        for (uint32_t b : declared_bindings(spirv(Shader::RasterFrag)))
            if (std::find(bindings_.begin(), bindings_.end(), b) == bindings_.end()) bindings_.push_back(b);
    }
    const char* name() const override { return "raster"; }
    std::vector<uint32_t> bindings() const override { return bindings_; }
    std::vector<uint32_t> writes() const override {
        return {std::begin(kGBufferImages), std::end(kGBufferImages)};  // as colour attachments; and kDepthImage
    }
    std::vector<Output> outputs() const override {
        std::vector<Output> out = gbuffer_outputs(VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT);
        out.push_back({kDepthImage, "depth", 4, kDepthFormat, VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT});
        return out;
    }
    VkShaderStageFlags shader_stages() const override {
        return VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT;
    }
    VkPipelineStageFlags pipeline_stages() const override {
        return VK_PIPELINE_STAGE_VERTEX_SHADER_BIT | VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT |
               VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
    }
    VkAccessFlags write_access() const override { return VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT; }

    void create_pipeline(const PassSetup& s, const FrameOutputs& outputs) override {
        render_pass_ = make_gbuffer_render_pass(s.ctx);
        std::array<VkImageView, kGBufferTargets + 1> views{};
        for (uint32_t i = 0; i < kGBufferTargets; ++i) views[i] = outputs.image(kGBufferImages[i]).view;
        views[kGBufferTargets] = outputs.image(kDepthImage).view;
        VkFramebufferCreateInfo fb{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
        fb.renderPass = render_pass_;
        fb.attachmentCount = static_cast<uint32_t>(views.size());
        fb.pAttachments = views.data();
        fb.width = width_;
        fb.height = height_;
        fb.layers = 1;
        VkFramebuffer framebuffer = VK_NULL_HANDLE;
        VK_CHECK(vkCreateFramebuffer(s.ctx.device(), &fb, nullptr, &framebuffer));
        framebuffer_ = UniqueFramebuffer(s.ctx.device(), framebuffer);
        for (const Draw& d : draws_) {
            UniquePipeline& p = d.cull ? culling_ : pipeline_;
            if (d.count > 0) p = make_raster_pipeline(s.ctx, pipeline_layout, render_pass_, d.cull);
        }
    }

    void record(VkCommandBuffer cmd) const override {
        std::array<VkClearValue, kGBufferTargets + 1> clears{};  // position.w = 0: no surface
        clears[kGBufferTargets].depthStencil = {1.0f, 0};
        VkRenderPassBeginInfo rp{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
        rp.renderPass = render_pass_;
        rp.framebuffer = framebuffer_;
        rp.renderArea = {{0, 0}, {width_, height_}};
        rp.clearValueCount = static_cast<uint32_t>(clears.size());
        rp.pClearValues = clears.data();
        vkCmdBeginRenderPass(cmd, &rp, VK_SUBPASS_CONTENTS_INLINE);
        VkViewport viewport{0.0f, 0.0f, float(width_), float(height_), 0.0f, 1.0f};
        VkRect2D scissor{{0, 0}, {width_, height_}};
        vkCmdSetViewport(cmd, 0, 1, &viewport);
        vkCmdSetScissor(cmd, 0, 1, &scissor);
        vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipeline_layout, 0, 1, &set, 0, nullptr);
        const VkDeviceSize offset = 0;
        vkCmdBindVertexBuffers(cmd, 0, 1, &vertices_, &offset);
        vkCmdBindIndexBuffer(cmd, indices_, 0, VK_INDEX_TYPE_UINT32);
        for (const Draw& d : draws_) {
            if (d.count == 0) continue;
            vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, d.cull ? culling_ : pipeline_);
            vkCmdDrawIndexed(cmd, d.count, 1, d.first, 0, 0);
        }
        vkCmdEndRenderPass(cmd);
    }

 private:
    uint32_t width_, height_;
    VkBuffer vertices_;
    VkBuffer indices_;           // the scene's index buffer, or ordered_indices_
    Buffer ordered_indices_;     // HVK_RASTER_ORDER_NEAR_FIRST: the corners object by object, near to far
    std::array<Draw, 2> draws_;  // in the order they are recorded
    std::vector<uint32_t> bindings_;
    UniqueRenderPass render_pass_;
    UniqueFramebuffer framebuffer_;
    UniquePipeline pipeline_;  // culls nothing
    UniquePipeline culling_;   // culls back faces
};
}  // namespace

std::unique_ptr<Pass> make_raster_pass(const PassSetup& s) { return std::make_unique<RasterPass>(s); }

}  // namespace hvk
