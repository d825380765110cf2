// One pass of the frame: its name, what it reads and writes (binding numbers of the binding table),
// the per-pixel outputs the frame makes for it, how its pipeline is created and how it records
// itself. The frame (frame.hpp) is a list of these; adding a pass is adding one (docs/architecture.md).
#pragma once
#include <vulkan/vulkan.h>

#include <algorithm>
#include <cstdint>
#include <map>
#include <vector>

#include "binding_table.hpp"
#include "buffers.hpp"
#include "context.hpp"
#include "handle.hpp"
#include "hybridvk.h"
#include "shaders.hpp"

namespace hvk {

struct SceneBuffers;
struct MapPlan;

// Host-only output ids, past the binding numbers: outputs no shader binds.
constexpr uint32_t kDepthImage = HVK_BINDING_COUNT;  // the raster pass's depth attachment

// A per-pixel output: an image (format set) or a storage buffer (format VK_FORMAT_UNDEFINED) of
// width x height x bytes_per_pixel bytes, made by the frame before any pass is created; or, with
// `size` set, a square image of that side and `layers` layers (6: a cube map).
struct Output {
    uint32_t id;  // binding number, or a host-only id
    const char* name;
    uint32_t bytes_per_pixel;
    VkFormat format;
    uint32_t usage;     // VkImageUsageFlags, or VkBufferUsageFlags for a buffer
    uint32_t size = 0;  // 0: the frame's width x height
    uint32_t layers = 1;
};

// What every pass is made from.
struct PassSetup {
    const Context& ctx;
    const hvk_config& cfg;
    const SceneBuffers& scene;
    const MapPlan* map;   // the shadow map's plan (shadow_map.hpp); null with rays
    bool skip_backfaces;  // the raster pass culls the meshes' back faces (proven exact: backfaces.hpp)
};

// The frame's per-pixel outputs by id.
struct FrameOutputs {
    std::map<uint32_t, Image> images;
    std::map<uint32_t, Buffer> buffers;
    const Image& image(uint32_t id) const;
    bool has_image(uint32_t id) const { return images.count(id) != 0; }
    const Buffer& buffer(uint32_t id) const;
};

class Pass {
 public:
    virtual ~Pass() = default;
    // Reported by the ABI (hvk_frame_passes); the CSV column of its time is <name>_ms.
    virtual const char* name() const = 0;
    // The set-0 bindings its shaders declare (shaders.hpp declared_bindings): all it reads and writes.
    virtual std::vector<uint32_t> bindings() const = 0;
    // Of what it binds or renders to, the ids it writes; it reads the rest of bindings().
    virtual std::vector<uint32_t> writes() const = 0;
    // The per-pixel outputs the frame makes for it (which later passes may read).
    virtual std::vector<Output> outputs() const { return {}; }
    // Where its work happens, for the barriers between passes (frame.cpp).
    virtual VkShaderStageFlags shader_stages() const { return VK_SHADER_STAGE_COMPUTE_BIT; }
    virtual VkPipelineStageFlags pipeline_stages() const { return VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT; }
    virtual VkAccessFlags write_access() const { return VK_ACCESS_SHADER_WRITE_BIT; }
    // Its pipeline, after the frame has made its outputs and this pass's set layout; timed
    // together with every other pass's (the frame's pipeline_ms: lavapipe compiles here).
    virtual void create_pipeline(const PassSetup& s, const FrameOutputs& outputs) = 0;
    // Binds its pipeline and set and draws or dispatches; the frame puts barriers and timestamps around it.
    virtual void record(VkCommandBuffer cmd) const = 0;
    // What it owns and binds itself (samplers), into the frame's table before the sets are written.
    virtual void bind(Resources&) const {}

    // Made by the frame from bindings() and shader_stages().
    UniqueDescriptorSetLayout set_layout;
    UniquePipelineLayout pipeline_layout;
    VkDescriptorSet set = VK_NULL_HANDLE;  // freed with the frame's pool
};

constexpr uint32_t groups(uint32_t pixels, uint32_t local_size) { return (pixels + local_size - 1) / local_size; }

// A compute pass of one shader: one invocation per pixel in workgroups of group_x x group_y
// (shader-declared), or a pass that overrides the dispatch.
class ComputePass : public Pass {
 public:
    ComputePass(Spirv code, std::vector<uint32_t> writes, uint32_t width, uint32_t height, uint32_t group_x,
                uint32_t group_y);
    std::vector<uint32_t> bindings() const override { return bindings_; }
    std::vector<uint32_t> writes() const override { return writes_; }
    void record(VkCommandBuffer cmd) const override;

 protected:
    // For a shader that takes its tile in strided order (glsl/common/tiles.glsl strided_tile):
    // strips * HVK_TILE_RUN x M workgroups in place of the tiles' grid, M runs a strip. M is
    // HVK_TILE_STRIP_RUNS, or half the runs of an image with fewer than twice that many, so that
    // two threads still take half of every strip each; or more, where the strips would outnumber
    // the 65535 workgroups along x that every Vulkan device dispatches (a 32768-pixel square image).
    void dispatch_strided_tiles() {
        constexpr uint32_t kMaxStrips = 65535 / HVK_TILE_RUN;
        const uint32_t runs = groups(groups_x_ * groups_y_, HVK_TILE_RUN);
        const uint32_t per_strip = std::max(std::clamp(runs / 2, 1u, HVK_TILE_STRIP_RUNS), groups(runs, kMaxStrips));
        groups_x_ = groups(runs, per_strip) * HVK_TILE_RUN;
        groups_y_ = per_strip;
    }
    Spirv code_;
    std::vector<uint32_t> bindings_, writes_;
    uint32_t groups_x_, groups_y_;
    UniquePipeline pipeline_;
};

}  // namespace hvk
