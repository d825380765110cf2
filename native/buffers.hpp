// Buffers and images with their memory. Device-local by default; host-visible staging buffers
// carry uploads and read-backs (on lavapipe both are the same memory, on a GPU they are not).
#pragma once
#include <vulkan/vulkan.h>

#include <cstdint>
#include <utility>

#include "context.hpp"
#include "handle.hpp"

namespace hvk {

// Counts an allocation against its context for as long as it lives (peak-memory reports).
class MemoryTicket {
 public:
    MemoryTicket() = default;
    MemoryTicket(const Context* ctx, uint64_t bytes) : ctx_(ctx), bytes_(bytes) { ctx_->count_allocation(bytes_); }
    MemoryTicket(MemoryTicket&& o) noexcept : ctx_(std::exchange(o.ctx_, nullptr)), bytes_(o.bytes_) {}
    MemoryTicket& operator=(MemoryTicket&& o) noexcept {
        if (this != &o) {
            release();
            ctx_ = std::exchange(o.ctx_, nullptr);
            bytes_ = o.bytes_;
        }
        return *this;
    }
    MemoryTicket(const MemoryTicket&) = delete;
    MemoryTicket& operator=(const MemoryTicket&) = delete;
    ~MemoryTicket() { release(); }

 private:
    void release() {
        if (ctx_ != nullptr) ctx_->count_free(bytes_);
        ctx_ = nullptr;
    }
    const Context* ctx_ = nullptr;
    uint64_t bytes_ = 0;
};

struct Buffer {
    UniqueBuffer buffer;
    UniqueMemory memory;
    VkDeviceSize size = 0;
    void* mapped = nullptr;  // non-null only for host-visible buffers (mapped for their lifetime)
    MemoryTicket ticket;
};

// A zero-size request still allocates a small buffer: Vulkan forbids empty buffers and an empty
// scene part (no objects, say) must still be bindable.
Buffer make_buffer(const Context& ctx, VkDeviceSize size, VkBufferUsageFlags usage, bool host_visible);
// A buffer with VK_BUFFER_USAGE_SHADER_DEVICE_ADDRESS_BIT (its memory is allocated for that): its address.
VkDeviceAddress device_address(const Context& ctx, const Buffer& buffer);
// A device-local buffer filled from host memory through a staging copy.
Buffer make_uploaded_buffer(const Context& ctx, const void* data, VkDeviceSize size, VkBufferUsageFlags usage);

struct Image {
    UniqueImage image;
    UniqueMemory memory;
    UniqueImageView view;
    VkFormat format = VK_FORMAT_UNDEFINED;
    uint32_t width = 0, height = 0;
    uint32_t layers = 1;  // 6: a cube map (cube-compatible, viewed as a cube)
    uint32_t texel_bytes = 0;
    MemoryTicket ticket;
};

// An RGBA32F view of the buffer for a uniform texel buffer binding: of all of it where the
// device's maxTexelBufferElements allows, else of its first so many texels (bound, never read:
// the configuration must then read the buffer as storage; texel_view_whole says which).
UniqueBufferView make_texel_view(const Context& ctx, const Buffer& buffer);
bool texel_view_whole(const Context& ctx, const Buffer& buffer);
VkDeviceSize texel_count(const Buffer& buffer);  // the buffer's 16-byte texels

// Refuses (HVK_ERROR_UNSUPPORTED, naming it) an image the device cannot make: beyond the format's
// maxResourceSize or the largest allocation. `what` names the image in the message.
void check_image_fits(const Context& ctx, uint32_t width, uint32_t height, VkFormat format, uint32_t texel_bytes,
                      VkImageUsageFlags usage, const char* what);

// layers 6 makes a cube map (square; its view is VK_IMAGE_VIEW_TYPE_CUBE).
Image make_image(const Context& ctx, uint32_t width, uint32_t height, VkFormat format, uint32_t texel_bytes,
                 VkImageUsageFlags usage, VkImageAspectFlags aspect, uint32_t layers = 1);

// Copies `image` (in GENERAL layout, last written by any pass) into host memory at `out`.
void read_image(const Context& ctx, const Image& image, void* out);
void read_buffer(const Context& ctx, const Buffer& buffer, void* out);

}  // namespace hvk
