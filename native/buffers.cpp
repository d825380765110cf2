#include "buffers.hpp"

#include <algorithm>
#include <cstring>
#include <string>

#include "check.hpp"

namespace hvk {

namespace {
UniqueMemory allocate(const Context& ctx, const VkMemoryRequirements& req, VkMemoryPropertyFlags props,
                      bool device_address = false) {
    const hvk_device_info& info = ctx.info();
    if (info.max_memory_allocation_size != 0 && req.size > info.max_memory_allocation_size)
        fail(HVK_ERROR_OUT_OF_MEMORY, "allocation of " + std::to_string(req.size) + " bytes exceeds the device's " +
                                          std::to_string(info.max_memory_allocation_size) + "-byte limit");
    VkMemoryAllocateInfo alloc{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
    alloc.allocationSize = req.size;
    alloc.memoryTypeIndex = ctx.memory_type(req.memoryTypeBits, props);
    VkMemoryAllocateFlagsInfo flags{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_FLAGS_INFO};
    flags.flags = VK_MEMORY_ALLOCATE_DEVICE_ADDRESS_BIT;
    if (device_address) alloc.pNext = &flags;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    VK_CHECK(vkAllocateMemory(ctx.device(), &alloc, nullptr, &memory));
    return UniqueMemory(ctx.device(), memory);
}
}  // namespace

Buffer make_buffer(const Context& ctx, VkDeviceSize size, VkBufferUsageFlags usage, bool host_visible) {
    Buffer b;
    b.size = std::max<VkDeviceSize>(size, 64);
    VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    info.size = b.size;
    info.usage = usage;
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    VkBuffer raw = VK_NULL_HANDLE;
    VK_CHECK(vkCreateBuffer(ctx.device(), &info, nullptr, &raw));
    b.buffer = UniqueBuffer(ctx.device(), raw);
    VkMemoryRequirements req;
    vkGetBufferMemoryRequirements(ctx.device(), raw, &req);
    const VkMemoryPropertyFlags props = host_visible
                                            ? VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT
                                            : VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT;
    b.memory = allocate(ctx, req, props, (usage & VK_BUFFER_USAGE_SHADER_DEVICE_ADDRESS_BIT) != 0);
    b.ticket = MemoryTicket(&ctx, req.size);
    VK_CHECK(vkBindBufferMemory(ctx.device(), raw, b.memory, 0));
    if (host_visible) VK_CHECK(vkMapMemory(ctx.device(), b.memory, 0, VK_WHOLE_SIZE, 0, &b.mapped));
    return b;
}

Buffer make_uploaded_buffer(const Context& ctx, const void* data, VkDeviceSize size, VkBufferUsageFlags usage) {
    Buffer dst = make_buffer(ctx, size, usage | VK_BUFFER_USAGE_TRANSFER_DST_BIT, false);
    if (size == 0) return dst;
    Buffer staging = make_buffer(ctx, size, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, true);
    std::memcpy(staging.mapped, data, size);
    ctx.run_once([&](VkCommandBuffer cmd) {
        VkBufferCopy region{0, 0, size};
        vkCmdCopyBuffer(cmd, staging.buffer, dst.buffer, 1, &region);
        // Uploads happen before any frame is recorded; make them visible to every later reader.
        VkMemoryBarrier barrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
        barrier.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
        barrier.dstAccessMask =
            VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_VERTEX_ATTRIBUTE_READ_BIT | VK_ACCESS_INDEX_READ_BIT;
        vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT,
                             VK_PIPELINE_STAGE_VERTEX_INPUT_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 1, &barrier,
                             0, nullptr, 0, nullptr);
    });
    return dst;
}

namespace {
constexpr VkDeviceSize kTexelBytes = 16;  // RGBA32F
}

VkDeviceSize texel_count(const Buffer& buffer) { return buffer.size / kTexelBytes; }

bool texel_view_whole(const Context& ctx, const Buffer& buffer) {
    return texel_count(buffer) <= ctx.info().max_texel_buffer_elements;
}

UniqueBufferView make_texel_view(const Context& ctx, const Buffer& buffer) {
    VkBufferViewCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO};
    info.buffer = buffer.buffer;
    info.format = VK_FORMAT_R32G32B32A32_SFLOAT;
    info.offset = 0;
    info.range = std::min<VkDeviceSize>(texel_count(buffer), ctx.info().max_texel_buffer_elements) * kTexelBytes;
    VkBufferView view = VK_NULL_HANDLE;
    VK_CHECK(vkCreateBufferView(ctx.device(), &info, nullptr, &view));
    return UniqueBufferView(ctx.device(), view);
}

void check_image_fits(const Context& ctx, uint32_t width, uint32_t height, VkFormat format, uint32_t texel_bytes,
                      VkImageUsageFlags usage, const char* what) {
    const VkDeviceSize bytes = VkDeviceSize(width) * height * texel_bytes;
    const VkDeviceSize limit = ctx.max_image_bytes(format, usage);
    if (bytes > limit)
        fail(HVK_ERROR_UNSUPPORTED, "resolution " + std::to_string(width) + "x" + std::to_string(height) + " needs " +
                                        std::to_string(bytes >> 20) + " MiB for the " + what +
                                        " image, above the device's " + std::to_string(limit >> 20) +
                                        " MiB limit for one image");
}

Image make_image(const Context& ctx, uint32_t width, uint32_t height, VkFormat format, uint32_t texel_bytes,
                 VkImageUsageFlags usage, VkImageAspectFlags aspect, uint32_t layers) {
    const bool cube = layers == 6;
    Image img;
    img.format = format;
    img.width = width;
    img.height = height;
    img.layers = layers;
    img.texel_bytes = texel_bytes;
    VkImageCreateInfo info{VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO};
    info.flags = cube ? VK_IMAGE_CREATE_CUBE_COMPATIBLE_BIT : 0;
    info.imageType = VK_IMAGE_TYPE_2D;
    info.format = format;
    info.extent = {width, height, 1};
    info.mipLevels = 1;
    info.arrayLayers = layers;
    info.samples = VK_SAMPLE_COUNT_1_BIT;
    info.tiling = VK_IMAGE_TILING_OPTIMAL;
    info.usage = usage;
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    info.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
    VkImage raw = VK_NULL_HANDLE;
    VK_CHECK(vkCreateImage(ctx.device(), &info, nullptr, &raw));
    img.image = UniqueImage(ctx.device(), raw);
    VkMemoryRequirements req;
    vkGetImageMemoryRequirements(ctx.device(), raw, &req);
    img.memory = allocate(ctx, req, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
    img.ticket = MemoryTicket(&ctx, req.size);
    VK_CHECK(vkBindImageMemory(ctx.device(), raw, img.memory, 0));

    VkImageViewCreateInfo view{VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO};
    view.image = raw;
    view.viewType = cube ? VK_IMAGE_VIEW_TYPE_CUBE : VK_IMAGE_VIEW_TYPE_2D;
    view.format = format;
    view.subresourceRange = {aspect, 0, 1, 0, layers};
    VkImageView raw_view = VK_NULL_HANDLE;
    VK_CHECK(vkCreateImageView(ctx.device(), &view, nullptr, &raw_view));
    img.view = UniqueImageView(ctx.device(), raw_view);
    return img;
}

VkDeviceAddress device_address(const Context& ctx, const Buffer& buffer) {
    VkBufferDeviceAddressInfo info{VK_STRUCTURE_TYPE_BUFFER_DEVICE_ADDRESS_INFO};
    info.buffer = buffer.buffer;
    return vkGetBufferDeviceAddress(ctx.device(), &info);
}

void read_image(const Context& ctx, const Image& image, void* out) {
    const VkDeviceSize size = VkDeviceSize(image.width) * image.height * image.texel_bytes;
    Buffer staging = make_buffer(ctx, size, VK_BUFFER_USAGE_TRANSFER_DST_BIT, true);
    ctx.run_once([&](VkCommandBuffer cmd) {
        // GENERAL -> TRANSFER_SRC_OPTIMAL for the copy, and back: the passes keep GENERAL.
        VkImageMemoryBarrier to_src{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
        to_src.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
        to_src.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
        to_src.oldLayout = VK_IMAGE_LAYOUT_GENERAL;
        to_src.newLayout = VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
        to_src.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        to_src.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        to_src.image = image.image;
        to_src.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
        vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
                             VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 0, nullptr, 0, nullptr, 1, &to_src);
        VkBufferImageCopy region{};
        region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
        region.imageExtent = {image.width, image.height, 1};
        vkCmdCopyImageToBuffer(cmd, image.image, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, staging.buffer, 1, &region);
        VkImageMemoryBarrier to_general = to_src;
        to_general.srcAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
        to_general.dstAccessMask = 0;
        to_general.oldLayout = VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL;
        to_general.newLayout = VK_IMAGE_LAYOUT_GENERAL;
        VkMemoryBarrier after{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
        after.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
        after.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
        vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT,
                             VK_PIPELINE_STAGE_HOST_BIT | VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, 0, 1, &after, 0, nullptr,
                             1, &to_general);
    });
    std::memcpy(out, staging.mapped, size);
}

void read_buffer(const Context& ctx, const Buffer& buffer, void* out) {
    Buffer staging = make_buffer(ctx, buffer.size, VK_BUFFER_USAGE_TRANSFER_DST_BIT, true);
    ctx.run_once([&](VkCommandBuffer cmd) {
        VkMemoryBarrier before{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
        before.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
        before.dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT;
        vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 1, &before,
                             0, nullptr, 0, nullptr);
        VkBufferCopy region{0, 0, buffer.size};
        vkCmdCopyBuffer(cmd, buffer.buffer, staging.buffer, 1, &region);
        VkMemoryBarrier after{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
        after.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
        after.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
        vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &after, 0, nullptr,
                             0, nullptr);
    });
    std::memcpy(out, staging.mapped, buffer.size);
}

}  // namespace hvk
