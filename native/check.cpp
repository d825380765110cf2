#include "check.hpp"

namespace hvk {

const char* result_name(VkResult r) {
    switch (r) {
#define HVK_CASE(x) \
    case x: return #x;
        HVK_CASE(VK_NOT_READY)
        HVK_CASE(VK_TIMEOUT)
        HVK_CASE(VK_INCOMPLETE)
        HVK_CASE(VK_ERROR_OUT_OF_HOST_MEMORY)
        HVK_CASE(VK_ERROR_OUT_OF_DEVICE_MEMORY)
        HVK_CASE(VK_ERROR_INITIALIZATION_FAILED)
        HVK_CASE(VK_ERROR_DEVICE_LOST)
        HVK_CASE(VK_ERROR_MEMORY_MAP_FAILED)
        HVK_CASE(VK_ERROR_LAYER_NOT_PRESENT)
        HVK_CASE(VK_ERROR_EXTENSION_NOT_PRESENT)
        HVK_CASE(VK_ERROR_FEATURE_NOT_PRESENT)
        HVK_CASE(VK_ERROR_INCOMPATIBLE_DRIVER)
        HVK_CASE(VK_ERROR_TOO_MANY_OBJECTS)
        HVK_CASE(VK_ERROR_FORMAT_NOT_SUPPORTED)
        HVK_CASE(VK_ERROR_FRAGMENTED_POOL)
        HVK_CASE(VK_ERROR_OUT_OF_POOL_MEMORY)
#undef HVK_CASE
        default: return "VkResult";
    }
}

void fail_vulkan(const char* call, VkResult r) {
    std::string name(call);
    name = name.substr(0, name.find('('));  // "vkCreateBuffer(dev, ...)" -> "vkCreateBuffer"
    const bool oom = r == VK_ERROR_OUT_OF_HOST_MEMORY || r == VK_ERROR_OUT_OF_DEVICE_MEMORY;
    throw Error(oom ? HVK_ERROR_OUT_OF_MEMORY : HVK_ERROR_VULKAN,
                name + " failed: " + result_name(r) + " (" + std::to_string(static_cast<int>(r)) + ")");
}

}  // namespace hvk
