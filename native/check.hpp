// Errors: every VkResult goes through VK_CHECK, which throws hvk::Error naming the call.
// The C API turns the exception into a status code and hvk_last_error() text.
#pragma once
#include <vulkan/vulkan.h>

#include <stdexcept>
#include <string>

#include "hybridvk.h"

namespace hvk {

struct Error : std::runtime_error {
    int status;
    Error(int status_code, const std::string& message) : std::runtime_error(message), status(status_code) {}
};

const char* result_name(VkResult r);
[[noreturn]] void fail_vulkan(const char* call, VkResult r);
[[noreturn]] inline void fail(int status, const std::string& message) { throw Error(status, message); }

}  // namespace hvk

#define VK_CHECK(call)                                                         \
    do {                                                                       \
        VkResult hvk_result_ = (call);                                         \
        if (hvk_result_ != VK_SUCCESS) ::hvk::fail_vulkan(#call, hvk_result_); \
    } while (0)
