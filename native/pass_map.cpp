// The map pass: the cube shadow map of a shadow-map frame (map.vert, map.frag). Each of the six
// faces is a render pass into one layer of a cube-compatible depth image, drawing only the objects
// whose bounding sphere meets its frustum (shadow_map.hpp MapPlan), all of them in one indexed draw
// from an index list built once per configuration; a face that draws nothing is never rendered
// and keeps the clear value 1 ("nothing nearer than far") it was given when the frame was made.
// The stored depth is the fragment's distance from the light's centre over far, as Sascha Willems'
// omnidirectional shadow-mapping example stores it (examples/shadowmappingomni): the lookup
// compares distances, so no face's projection enters it.
#include <algorithm>
#include <array>

#include "check.hpp"
#include "passes.hpp"
#include "pipelines.hpp"
#include "scene.hpp"
#include "shaders.hpp"
#include "shadow_map.hpp"

namespace hvk {

namespace {
class MapPass : public Pass {
 public:
    explicit MapPass(const PassSetup& s) : size_(s.cfg.map_size), faces_(s.map->objects) {
        bindings_ = declared_bindings(spirv(Shader::MapVert));
        for (uint32_t b : declared_bindings(spirv(Shader::MapFrag)))
            if (std::find(bindings_.begin(), bindings_.end(), b) == bindings_.end()) bindings_.push_back(b);
        // Face k's triangles: the corners of its objects, one run after another in one index list.
        uint32_t first = 0;
        for (uint32_t k = 0; k < HVK_MAP_FACES; ++k) {
            first_[k] = first;
            for (uint32_t o : faces_[k]) first += 3 * s.scene.host_objects[o].range.y;
            count_[k] = first - first_[k];
        }
    }
    const char* name() const override { return "map"; }
    std::vector<uint32_t> bindings() const override { return bindings_; }
    std::vector<uint32_t> writes() const override { return {HVK_BINDING_SHADOW_MAP}; }  // as a depth attachment
    std::vector<Output> outputs() const override {
        return {
            {HVK_BINDING_SHADOW_MAP, "shadow map", 4, kDepthFormat,
             VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT | VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT,
             size_, HVK_MAP_FACES}};
    }
    VkShaderStageFlags shader_stages() const override {
        return VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT;
    }
    VkPipelineStageFlags pipeline_stages() const override {
        return VK_PIPELINE_STAGE_VERTEX_SHADER_BIT | VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT |
               VK_PIPELINE_STAGE_EARLY_FRAGMENT_TESTS_BIT | VK_PIPELINE_STAGE_LATE_FRAGMENT_TESTS_BIT;
    }
    VkAccessFlags write_access() const override { return VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT; }

    void create_pipeline(const PassSetup& s, const FrameOutputs& outputs) override {
        const Image& map = outputs.image(HVK_BINDING_SHADOW_MAP);
        clear_faces(s.ctx, map.image);
        render_pass_ = make_map_render_pass(s.ctx);
        for (uint32_t k = 0; k < HVK_MAP_FACES; ++k) {
            if (count_[k] == 0) continue;  // skipped: never rendered, so it needs no framebuffer
            VkImageViewCreateInfo view{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
            view.image = map.image;
            view.viewType = VK_IMAGE_VIEW_TYPE_2D;
            view.format = kDepthFormat;
            view.subresourceRange = {VK_IMAGE_ASPECT_DEPTH_BIT, 0, 1, k, 1};
            VkImageView raw_view = VK_NULL_HANDLE;
            VK_CHECK(vkCreateImageView(s.ctx.device(), &view, nullptr, &raw_view));
            views_[k] = UniqueImageView(s.ctx.device(), raw_view);
            VkImageView attachment = views_[k];
            VkFramebufferCreateInfo fb{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
            fb.renderPass = render_pass_;
            fb.attachmentCount = 1;
            fb.pAttachments = &attachment;
            fb.width = size_;
            fb.height = size_;
            fb.layers = 1;
            VkFramebuffer framebuffer = VK_NULL_HANDLE;
            VK_CHECK(vkCreateFramebuffer(s.ctx.device(), &fb, nullptr, &framebuffer));
            framebuffers_[k] = UniqueFramebuffer(s.ctx.device(), framebuffer);
        }
        std::vector<uint32_t> indices;  // the corners of each face's objects, as their vertex records
        indices.reserve(first_.back() + count_.back());
        for (uint32_t k = 0; k < HVK_MAP_FACES; ++k)
            for (uint32_t o : faces_[k]) {
                const UVec4& range = s.scene.host_objects[o].range;
                for (uint32_t v = 3 * range.x; v < 3 * (range.x + range.y); ++v)
                    indices.push_back(s.scene.host_corner_vertex[v]);
            }
        index_buffer_ = make_uploaded_buffer(s.ctx, indices.data(), indices.size() * sizeof(uint32_t),
                                             VK_BUFFER_USAGE_INDEX_BUFFER_BIT);
        vertices_ = s.scene.map_vertices.buffer;  // made for this configuration (Renderer::configure)
        pipeline_ = make_map_pipeline(s.ctx, pipeline_layout, render_pass_);
    }

    void record(VkCommandBuffer cmd) const override {
        for (uint32_t k = 0; k < HVK_MAP_FACES; ++k) {
            if (count_[k] == 0) continue;
            VkClearValue clear{};
            clear.depthStencil = {1.0f, 0};
            VkRenderPassBeginInfo rp{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
            rp.renderPass = render_pass_;
            rp.framebuffer = framebuffers_[k];
            rp.renderArea = {{0, 0}, {size_, size_}};
            rp.clearValueCount = 1;
            rp.pClearValues = &clear;
            vkCmdBeginRenderPass(cmd, &rp, VK_SUBPASS_CONTENTS_INLINE);
            VkViewport viewport{0.0f, 0.0f, float(size_), float(size_), 0.0f, 1.0f};
            VkRect2D scissor{{0, 0}, {size_, size_}};
            vkCmdSetViewport(cmd, 0, 1, &viewport);
            vkCmdSetScissor(cmd, 0, 1, &scissor);
            vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipeline_);
            vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipeline_layout, 0, 1, &set, 0, nullptr);
            const VkDeviceSize offset = 0;
            vkCmdBindVertexBuffers(cmd, 0, 1, &vertices_, &offset);
            vkCmdBindIndexBuffer(cmd, index_buffer_.buffer, 0, VK_INDEX_TYPE_UINT32);
            // The face index reaches map.vert as gl_InstanceIndex (firstInstance), which picks its projection.
            vkCmdDrawIndexed(cmd, count_[k], 1, first_[k], 0, k);
            vkCmdEndRenderPass(cmd);
        }
    }

 private:
    // Every face to depth 1 (nothing nearer than far) and to the layout the lookup samples, once:
    // skipped faces stay so; rendered ones are cleared again by their render pass every frame.
    static void clear_faces(const Context& ctx, VkImage image) {
        ctx.run_once([&](VkCommandBuffer cmd) {
            const VkImageSubresourceRange all{VK_IMAGE_ASPECT_DEPTH_BIT, 0, 1, 0, HVK_MAP_FACES};
            VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
            b.srcAccessMask = 0;
            b.dstAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
            b.oldLayout = VK_IMAGE_LAYOUT_UNDEFINED;
            b.newLayout = VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL;
            b.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
            b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
            b.image = image;
            b.subresourceRange = all;
            vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 0, nullptr,
                                 0, nullptr, 1, &b);
            const VkClearDepthStencilValue far{1.0f, 0};
            vkCmdClearDepthStencilImage(cmd, image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, &far, 1, &all);
            b.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
            b.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT;
            b.oldLayout = VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL;
            b.newLayout = VK_IMAGE_LAYOUT_DEPTH_STENCIL_READ_ONLY_OPTIMAL;
            vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT,
                                 VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_EARLY_FRAGMENT_TESTS_BIT, 0,
                                 0, nullptr, 0, nullptr, 1, &b);
        });
    }

    uint32_t size_;
    VkBuffer vertices_ = VK_NULL_HANDLE;                      // the scene's records (SceneBuffers::map_vertices)
    std::array<std::vector<uint32_t>, HVK_MAP_FACES> faces_;  // objects each face draws
    std::vector<uint32_t> bindings_;
    std::array<uint32_t, HVK_MAP_FACES> first_{}, count_{};
    Buffer index_buffer_;
    UniqueRenderPass render_pass_;
    std::array<UniqueImageView, HVK_MAP_FACES> views_;
    std::array<UniqueFramebuffer, HVK_MAP_FACES> framebuffers_;
    UniquePipeline pipeline_;
};
}  // namespace

std::unique_ptr<Pass> make_map_pass(const PassSetup& s) { return std::make_unique<MapPass>(s); }

}  // namespace hvk
