// One configuration's validity, checked once here before anything is allocated: input ranges,
// the device's limits, and lavapipe's loop cap. The C ABI's hvk_check_config, the Python side's
// --accel auto and the stability suite all ask this, rather than re-deriving any of it.
#pragma once
#include <cstdint>

#include "bvh.hpp"
#include "hybridvk.h"

namespace hvk {

struct SceneBuffers;

// The shadow pass's workgroup: invocations per group (hvk_config.shadow_group_*; 0 x 0 means
// HVK_LOCAL_SIZE square), invocations along x (with sample lanes, spp per pixel) and pixels each
// invocation shades down its column (bundle traversal's rows, else 1).
struct ShadowGroup {
    uint32_t x, y, lanes_x, rows;
};
ShadowGroup shadow_group(const hvk_config& c);

// Bundle traversal's candidate capacity (hvk_config.bundle_capacity; 0 means HVK_BUNDLE_CAPACITY).
uint32_t bundle_capacity(const hvk_config& c);

// What the configuration's BVH is built for (hvk_config.bvh_sah, with its light).
SahMeasure sah_measure(const hvk_config& c);

// Ranges and device limits of every field (HVK_ERROR_INVALID_ARGUMENT / HVK_ERROR_UNSUPPORTED).
void check_config(const hvk_config& c, const hvk_device_info& info);

// Refuses a brute-force configuration whose loops must run past the driver's loop cap (probed:
// hvk_device_info.loop_iteration_cap): its answer would be silently wrong. Only lower bounds are
// checked; the counting pass detects the rest at run time. skip_enclosure: the enclosure skip
// applies (its triangles are not looped over).
void check_loop_cap(const hvk_config& c, const SceneBuffers& s, bool skip_enclosure, uint32_t cap);

}  // namespace hvk
