// Pipelines: compute pipelines with specialization constants, the raster pipeline with its render
// pass, and the shadow map's. Their layouts come from the binding table (binding_table.hpp).
#pragma once
#include <vulkan/vulkan.h>

#include <vector>

#include "context.hpp"
#include "handle.hpp"
#include "shaders.hpp"

namespace hvk {

// Specialization constant `id` gets `value` (all ours are 32-bit: uint or bool).
struct Specialization {
    uint32_t id;
    uint32_t value;
};
UniquePipeline make_compute_pipeline(const Context& ctx, VkPipelineLayout layout, Spirv code,
                                     const std::vector<Specialization>& constants);

// G-buffer formats, in attachment order: position, normal, phong, ambient; then depth.
constexpr VkFormat kGBufferFormat = VK_FORMAT_R32G32B32A32_SFLOAT;
constexpr uint32_t kGBufferTargets = 4;
constexpr VkFormat kDepthFormat = VK_FORMAT_D32_SFLOAT;

UniqueRenderPass make_gbuffer_render_pass(const Context& ctx);
// cull_back_faces: only where backfaces.hpp proves it exact.
UniquePipeline make_raster_pipeline(const Context& ctx, VkPipelineLayout layout, VkRenderPass pass,
                                    bool cull_back_faces);

// The shadow map's faces: a depth-only render pass (kDepthFormat, cleared, left for sampling) and
// its pipeline (map.vert, map.frag: the fragment's distance from the light's centre as its depth).
UniqueRenderPass make_map_render_pass(const Context& ctx);
UniquePipeline make_map_pipeline(const Context& ctx, VkPipelineLayout layout, VkRenderPass pass);

}  // namespace hvk
