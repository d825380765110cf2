// The raster pass: the scene's triangles drawn into the G-buffer (raster.vert, raster.frag).
#include <algorithm>
#include <array>
#include <cmath>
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
// Is the eye behind the triangle's plane by more than the margin (the angle it sees the plane at,
// in radians)? Then the device, whose facing comes from the projected corners, finds it a back
// face too, but for a sliver whose projected area rounds to the other sign: a back face of a
// closed mesh, behind a front face of it, so at most a depth-buffer tie (backfaces.hpp).
constexpr double kBackFacingMargin = 1e-4;
bool clearly_back_facing(const Vec4& a, const Vec4& b, const Vec4& c, const float* eye) {
    const double e[3] = {double(b.x) - a.x, double(b.y) - a.y, double(b.z) - a.z};
    const double f[3] = {double(c.x) - a.x, double(c.y) - a.y, double(c.z) - a.z};
    const double n[3] = {e[1] * f[2] - e[2] * f[1], e[2] * f[0] - e[0] * f[2], e[0] * f[1] - e[1] * f[0]};
    const double v[3] = {double(eye[0]) - a.x, double(eye[1]) - a.y, double(eye[2]) - a.z};
    const double nn = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    const double vv = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    return n[0] * v[0] + n[1] * v[1] + n[2] * v[2] < -kBackFacingMargin * nn * vv;
}

// The scene's vertex records and corners, object by object in the configured order, each record
// where its first corner comes (so the draw reads its vertices in order, as the scene's own order
// does; measured: nearest-first corners over the scene's record order cost more than they save).
// The enclosure (object 0 when the scene has one) stays first: it is drawn without culling
// (record()). With the back-face skip the meshes' clear back faces are left out here: the device
// would cull them, after shading their corners and assembling them on the one thread that bins.
struct DrawGeometry {
    std::vector<RasterVertex> vertices;
    std::vector<uint32_t> indices;
};
DrawGeometry draw_geometry(const SceneBuffers& scene, const hvk_config& cfg, bool skip_backfaces) {
    const std::vector<Object>& objects = scene.host_objects;
    std::vector<uint32_t> order(objects.size());
    std::iota(order.begin(), order.end(), 0u);
    if (cfg.draw_order == HVK_DRAW_ORDER_NEAR_FIRST) {
        // Nearest first, so that the depth test rejects hidden fragments before they are shaded.
        std::vector<double> near(objects.size());
        for (size_t k = 0; k < objects.size(); ++k) {
            const Vec4& b = objects[k].sphere;
            const double dx = double(b.x) - cfg.eye[0], dy = double(b.y) - cfg.eye[1], dz = double(b.z) - cfg.eye[2];
            near[k] = std::sqrt(dx * dx + dy * dy + dz * dz) - double(b.w);
        }
        const auto first = order.begin() + (scene.enclosure_triangles > 0 ? 1 : 0);
        std::stable_sort(first, order.end(), [&](uint32_t a, uint32_t b) { return near[a] < near[b]; });
    }
    constexpr uint32_t kUnplaced = ~0u;
    std::vector<uint32_t> placed(scene.host_vertices.size(), kUnplaced);
    DrawGeometry g;
    g.vertices.reserve(scene.host_vertices.size());
    g.indices.reserve(scene.host_corner_vertex.size());
    const std::vector<uint32_t>& corners = scene.host_corner_vertex;
    for (uint32_t k : order) {
        const UVec4& range = objects[k].range;
        const bool culled = skip_backfaces && (k > 0 || scene.enclosure_triangles == 0);
        for (size_t t = range.x; t < size_t(range.x) + range.y; ++t) {
            if (culled && clearly_back_facing(scene.host_vertices[corners[3 * t]].position,
                                              scene.host_vertices[corners[3 * t + 1]].position,
                                              scene.host_vertices[corners[3 * t + 2]].position, cfg.eye))
                continue;
            for (size_t c = 3 * t; c < 3 * t + 3; ++c) {
                const uint32_t v = corners[c];
                if (placed[v] == kUnplaced) {
                    placed[v] = static_cast<uint32_t>(g.vertices.size());
                    g.vertices.push_back(scene.host_vertices[v]);
                }
                g.indices.push_back(placed[v]);
            }
        }
    }
    return g;
}

class RasterPass : public Pass {
 public:
    explicit RasterPass(const PassSetup& s)
        : width_(s.cfg.width), height_(s.cfg.height), skip_backfaces_(s.skip_backfaces) {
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
        const DrawGeometry g = draw_geometry(s.scene, s.cfg, skip_backfaces_);
        index_count_ = static_cast<uint32_t>(g.indices.size());
        culled_from_ = skip_backfaces_ ? s.scene.enclosure_triangles * 3 : index_count_;
        vertices_ = make_uploaded_buffer(s.ctx, g.vertices.data(), g.vertices.size() * sizeof(RasterVertex),
                                         VK_BUFFER_USAGE_VERTEX_BUFFER_BIT);
        indices_ = make_uploaded_buffer(s.ctx, g.indices.data(), g.indices.size() * sizeof(uint32_t),
                                        VK_BUFFER_USAGE_INDEX_BUFFER_BIT);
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
        const VkBuffer vertices = vertices_.buffer;
        vkCmdBindVertexBuffers(cmd, 0, 1, &vertices, &offset);
        vkCmdBindIndexBuffer(cmd, indices_.buffer, 0, VK_INDEX_TYPE_UINT32);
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
    Buffer vertices_, indices_;  // the scene's records and corners in the configured draw order (draw_geometry)
    bool skip_backfaces_;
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
