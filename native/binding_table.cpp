#include "binding_table.hpp"

#include <map>
#include <string>

#include "check.hpp"

namespace hvk {

namespace {
struct BindingKind {
    uint32_t binding;
    VkDescriptorType type;
    const char* name;
};

// In binding-number order (checked below); hvk_constants.h says what each holds.
constexpr BindingKind kTable[] = {
    {HVK_BINDING_FRAME, VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, "frame parameters"},
    {HVK_BINDING_POSITION, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, "G-buffer position"},
    {HVK_BINDING_NORMAL, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, "G-buffer normal"},
    {HVK_BINDING_TRIANGLES, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, "triangles"},
    {HVK_BINDING_OBJECTS, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, "objects"},
    {HVK_BINDING_SHADOW, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, "shadow factor"},
    {HVK_BINDING_TEST_COUNTS, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, "test counts"},
    {HVK_BINDING_TRI_SHADING, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, "triangle shading"},
    {HVK_BINDING_PHONG, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, "Phong colour"},
    {HVK_BINDING_AMBIENT, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, "ambient colour"},
    {HVK_BINDING_FINAL, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, "final image"},
    {HVK_BINDING_BVH_NODES, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, "BVH nodes"},
    {HVK_BINDING_BVH_IDS, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, "BVH triangle ids"},
    {HVK_BINDING_BVH_TEXELS, VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, "BVH node texels"},
    {HVK_BINDING_TRI_TEXELS, VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, "triangle texels"},
    {HVK_BINDING_PROBE, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, "loop-cap probe"},
    {HVK_BINDING_TLAS, VK_DESCRIPTOR_TYPE_ACCELERATION_STRUCTURE_KHR, "top-level acceleration structure"},
    {HVK_BINDING_SHADOW_MAP, VK_DESCRIPTOR_TYPE_SAMPLED_IMAGE, "shadow map"},
    {HVK_BINDING_MAP_COMPARE, VK_DESCRIPTOR_TYPE_SAMPLER, "shadow-map compare sampler"},
    {HVK_BINDING_MAP_NEAREST, VK_DESCRIPTOR_TYPE_SAMPLER, "shadow-map nearest sampler"},
    {HVK_BINDING_SHADOW_AUX, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, "shadow outputs for the denoiser"},
    {HVK_BINDING_DENOISED, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, "denoised shadow factor"},
    {HVK_BINDING_DENOISE_A, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, "denoiser stage A"},
    {HVK_BINDING_DENOISE_B, VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, "denoiser stage B"},
    {HVK_BINDING_GRID_TEXELS, VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, "grid texels"},
};
static_assert(sizeof kTable / sizeof kTable[0] == HVK_BINDING_COUNT, "one table entry per HVK_BINDING_*");
constexpr bool in_order() {
    for (uint32_t i = 0; i < HVK_BINDING_COUNT; ++i)
        if (kTable[i].binding != i) return false;
    return true;
}
static_assert(in_order(), "the binding table is indexed by binding number");

const BindingKind& kind(uint32_t binding) {
    if (binding >= HVK_BINDING_COUNT)
        fail(HVK_ERROR_VULKAN, "a shader declares binding " + std::to_string(binding) + ", not in the binding table");
    return kTable[binding];
}
}  // namespace

VkDescriptorType descriptor_type(uint32_t binding) { return kind(binding).type; }
const char* binding_name(uint32_t binding) { return kind(binding).name; }

void Resources::buffer(uint32_t binding, VkBuffer buffer) {
    if (descriptor_type(binding) != VK_DESCRIPTOR_TYPE_STORAGE_BUFFER &&
        descriptor_type(binding) != VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER)
        fail(HVK_ERROR_VULKAN, std::string("a buffer bound as ") + binding_name(binding));
    bound_[binding].buffer = buffer;
}

void Resources::image(uint32_t binding, VkImageView view, VkImageLayout layout) {
    if (descriptor_type(binding) != VK_DESCRIPTOR_TYPE_STORAGE_IMAGE &&
        descriptor_type(binding) != VK_DESCRIPTOR_TYPE_SAMPLED_IMAGE)
        fail(HVK_ERROR_VULKAN, std::string("an image bound as ") + binding_name(binding));
    bound_[binding].view = view;
    bound_[binding].layout = layout;
}

void Resources::sampler(uint32_t binding, VkSampler sampler) {
    if (descriptor_type(binding) != VK_DESCRIPTOR_TYPE_SAMPLER)
        fail(HVK_ERROR_VULKAN, std::string("a sampler bound as ") + binding_name(binding));
    bound_[binding].sampler = sampler;
}

void Resources::texels(uint32_t binding, VkBufferView view) {
    if (descriptor_type(binding) != VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER)
        fail(HVK_ERROR_VULKAN, std::string("a texel view bound as ") + binding_name(binding));
    bound_[binding].texels = view;
}

void Resources::accel(uint32_t binding, VkAccelerationStructureKHR structure) {
    if (descriptor_type(binding) != VK_DESCRIPTOR_TYPE_ACCELERATION_STRUCTURE_KHR)
        fail(HVK_ERROR_VULKAN, std::string("an acceleration structure bound as ") + binding_name(binding));
    bound_[binding].structure = structure;
}

void Resources::write(VkDevice device, VkDescriptorSet set, const std::vector<uint32_t>& bindings,
                      const char* pass) const {
    // Reserved up front: the writes point into these.
    std::vector<VkDescriptorBufferInfo> buffer_infos;
    std::vector<VkDescriptorImageInfo> image_infos;
    std::vector<VkWriteDescriptorSetAccelerationStructureKHR> structures;
    buffer_infos.reserve(bindings.size());
    image_infos.reserve(bindings.size());
    structures.reserve(bindings.size());
    std::vector<VkWriteDescriptorSet> writes;
    for (uint32_t b : bindings) {
        const Bound& r = bound_[kind(b).binding];
        VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
        w.dstSet = set;
        w.dstBinding = b;
        w.descriptorCount = 1;
        w.descriptorType = descriptor_type(b);
        bool present = false;
        switch (w.descriptorType) {
            case VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER:
                present = r.texels != VK_NULL_HANDLE;
                w.pTexelBufferView = &r.texels;
                break;
            case VK_DESCRIPTOR_TYPE_ACCELERATION_STRUCTURE_KHR:
                present = r.structure != VK_NULL_HANDLE;
                structures.push_back({VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET_ACCELERATION_STRUCTURE_KHR});
                structures.back().accelerationStructureCount = 1;
                structures.back().pAccelerationStructures = &r.structure;
                w.pNext = &structures.back();
                break;
            case VK_DESCRIPTOR_TYPE_STORAGE_IMAGE:
            case VK_DESCRIPTOR_TYPE_SAMPLED_IMAGE:
                present = r.view != VK_NULL_HANDLE;
                image_infos.push_back({VK_NULL_HANDLE, r.view, r.layout});
                w.pImageInfo = &image_infos.back();
                break;
            case VK_DESCRIPTOR_TYPE_SAMPLER:
                present = r.sampler != VK_NULL_HANDLE;
                image_infos.push_back({r.sampler, VK_NULL_HANDLE, VK_IMAGE_LAYOUT_UNDEFINED});
                w.pImageInfo = &image_infos.back();
                break;
            default:
                present = r.buffer != VK_NULL_HANDLE;
                buffer_infos.push_back({r.buffer, 0, VK_WHOLE_SIZE});
                w.pBufferInfo = &buffer_infos.back();
                break;
        }
        if (!present)
            fail(HVK_ERROR_VULKAN, std::string("the ") + pass + " pass binds the " + binding_name(b) + " (binding " +
                                       std::to_string(b) + "), which this frame does not have");
        writes.push_back(w);
    }
    vkUpdateDescriptorSets(device, static_cast<uint32_t>(writes.size()), writes.data(), 0, nullptr);
}

UniqueDescriptorSetLayout make_set_layout(const Context& ctx, const std::vector<uint32_t>& bindings,
                                          VkShaderStageFlags stages) {
    std::vector<VkDescriptorSetLayoutBinding> entries;
    for (uint32_t b : bindings) entries.push_back({b, descriptor_type(b), 1, stages, nullptr});
    VkDescriptorSetLayoutCreateInfo info{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
    info.bindingCount = static_cast<uint32_t>(entries.size());
    info.pBindings = entries.data();
    VkDescriptorSetLayout layout = VK_NULL_HANDLE;
    VK_CHECK(vkCreateDescriptorSetLayout(ctx.device(), &info, nullptr, &layout));
    return UniqueDescriptorSetLayout(ctx.device(), layout);
}

UniquePipelineLayout make_pipeline_layout(const Context& ctx, VkDescriptorSetLayout set_layout) {
    VkPipelineLayoutCreateInfo info{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
    info.setLayoutCount = 1;
    info.pSetLayouts = &set_layout;
    VkPipelineLayout layout = VK_NULL_HANDLE;
    VK_CHECK(vkCreatePipelineLayout(ctx.device(), &info, nullptr, &layout));
    return UniquePipelineLayout(ctx.device(), layout);
}

std::vector<VkDescriptorPoolSize> pool_sizes(const std::vector<std::vector<uint32_t>>& sets) {
    std::map<VkDescriptorType, uint32_t> counts;
    for (const auto& set : sets)
        for (uint32_t b : set) ++counts[descriptor_type(b)];
    std::vector<VkDescriptorPoolSize> sizes;
    for (const auto& [type, n] : counts) sizes.push_back({type, n});
    return sizes;
}

}  // namespace hvk
