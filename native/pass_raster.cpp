// The raster pass: the scene's triangles drawn into the G-buffer (raster.vert, raster.frag).
#include <algorithm>
#include <array>
#include <iterator>

#include "check.hpp"
#include "pass_gbuffer.hpp"
#include "passes.hpp"
#include "pipelines.hpp"
#include "raster_geometry.hpp"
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
class RasterPass : public Pass {
 public:
    explicit RasterPass(const PassSetup& s) : width_(s.cfg.width), height_(s.cfg.height) {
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
        const RasterGeometry& g = s.scene.raster;  // made for this configuration (Renderer::configure)
        vertices_ = g.vertices.buffer;
        indices_ = g.indices.buffer;
        index_count_ = g.index_count;
        culled_from_ = s.skip_backfaces ? s.scene.enclosure_triangles * 3 : index_count_;
        if (culled_from_ > 0) pipeline_ = make_raster_pipeline(s.ctx, pipeline_layout, render_pass_, false);
        if (culled_from_ < index_count_) culling_ = make_raster_pipeline(s.ctx, pipeline_layout, render_pass_, true);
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
        // The enclosure (seen from inside) and any mesh the back-face skip cannot prove drawn
        // whole; then the proven closed meshes with their back faces culled.
        if (culled_from_ > 0) {
            vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipeline_);
            vkCmdDrawIndexed(cmd, culled_from_, 1, 0, 0, 0);
        }
        if (culled_from_ < index_count_) {
            vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, culling_);
            vkCmdDrawIndexed(cmd, index_count_ - culled_from_, 1, culled_from_, 0, 0);
        }
        vkCmdEndRenderPass(cmd);
    }

 private:
    uint32_t width_, height_;
    VkBuffer vertices_ = VK_NULL_HANDLE, indices_ = VK_NULL_HANDLE;  // the scene's RasterGeometry
    uint32_t index_count_ = 0;
    uint32_t culled_from_ = 0;  // the first index drawn with back faces culled (index_count_: none)
    std::vector<uint32_t> bindings_;
    UniqueRenderPass render_pass_;
    UniqueFramebuffer framebuffer_;
    UniquePipeline pipeline_;  // culls nothing
    UniquePipeline culling_;   // culls back faces
};
}  // namespace

std::unique_ptr<Pass> make_raster_pass(const PassSetup& s) { return std::make_unique<RasterPass>(s); }

}  // namespace hvk
