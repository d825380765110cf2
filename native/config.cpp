#include "config.hpp"

#include <cmath>
#include <string>

#include "check.hpp"
#include "scene.hpp"

namespace hvk {

namespace {
bool finite3(const float* v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

// Every enumerated field of hvk_config and how many values it has (hvk_constants.h).
struct EnumField {
    const char* name;
    uint32_t hvk_config::*field;
    uint32_t count;
};
constexpr EnumField kEnums[] = {
    {"accel", &hvk_config::accel, HVK_ACCEL_COUNT},
    {"primary", &hvk_config::primary, HVK_PRIMARY_COUNT},
    {"sampler", &hvk_config::sampler, HVK_SAMPLER_COUNT},
    {"intersect", &hvk_config::intersect, HVK_INTERSECT_COUNT},
    {"origin", &hvk_config::origin, HVK_ORIGIN_COUNT},
    {"bvh_node_fetch", &hvk_config::bvh_node_fetch, HVK_FETCH_COUNT},
    {"triangle_fetch", &hvk_config::triangle_fetch, HVK_FETCH_COUNT},
    {"sample_lanes", &hvk_config::sample_lanes, 2},
    {"as_order", &hvk_config::as_order, HVK_AS_ORDER_COUNT},
    {"shadows", &hvk_config::shadows, HVK_SHADOWS_COUNT},
    {"denoise", &hvk_config::denoise, HVK_DENOISE_COUNT},
    {"traversal", &hvk_config::traversal, HVK_TRAVERSAL_COUNT},
    {"bundle_bound", &hvk_config::bundle_bound, HVK_BUNDLE_BOUND_COUNT},
    {"any_hit_walk", &hvk_config::any_hit_walk, HVK_WALK_COUNT},
    {"bvh_sah", &hvk_config::bvh_sah, HVK_BVH_SAH_COUNT},
    {"draw_order", &hvk_config::draw_order, HVK_DRAW_ORDER_COUNT},
};

// What bundle traversal's shader asks of the device's subgroups (glsl/common/bundle.glsl).
constexpr uint32_t kBundleSubgroupOps = VK_SUBGROUP_FEATURE_BASIC_BIT | VK_SUBGROUP_FEATURE_VOTE_BIT |
                                        VK_SUBGROUP_FEATURE_ARITHMETIC_BIT | VK_SUBGROUP_FEATURE_BALLOT_BIT;

// The shadow map's fields: in range with a map technique; with rays unused, so 0 or in range
// (a bad value is refused whichever technique asked for it).
void check_map(const hvk_config& c, const hvk_device_info& info) {
    const bool map = c.shadows != HVK_SHADOWS_RAYS;
    auto bad = [](const std::string& what) { fail(HVK_ERROR_INVALID_ARGUMENT, what); };
    if ((map || c.map_size != 0) && (c.map_size < HVK_MAP_MIN_SIZE || c.map_size > HVK_MAP_MAX_SIZE))
        bad("map size " + std::to_string(c.map_size) + " must be in " + std::to_string(HVK_MAP_MIN_SIZE) + ".." +
            std::to_string(HVK_MAP_MAX_SIZE));
    if ((map || c.map_taps != 0) && (c.map_taps < 1 || c.map_taps > HVK_MAP_MAX_TAPS))
        bad("map taps " + std::to_string(c.map_taps) + " must be in 1.." + std::to_string(HVK_MAP_MAX_TAPS));
    if (!(c.map_bias >= 0.0f && c.map_bias <= 64.0f)) bad("map bias must be in 0..64 texels");
    if (!map) return;
    if (c.adaptive != 0 || c.sample_lanes != 0)
        bad("adaptive sampling and sample lanes apply to rays, not a shadow map");
    if (c.denoise != HVK_DENOISE_NONE) bad("a denoiser filters the rays' estimate, not a shadow map's lookup");
    if (c.map_size > info.max_image_dimension_cube)
        fail(HVK_ERROR_UNSUPPORTED, "map size " + std::to_string(c.map_size) +
                                        " exceeds the device's maxImageDimensionCube " +
                                        std::to_string(info.max_image_dimension_cube));
}
}  // namespace

ShadowGroup shadow_group(const hvk_config& c) {
    const uint32_t x = c.shadow_group_x == 0 ? HVK_LOCAL_SIZE : c.shadow_group_x;
    const uint32_t y = c.shadow_group_y == 0 ? HVK_LOCAL_SIZE : c.shadow_group_y;
    const uint32_t rows = c.traversal != HVK_TRAVERSAL_BUNDLE ? 1u
                          : c.bundle_rows != 0                ? c.bundle_rows
                          : c.spp >= HVK_BUNDLE_MANY_SPP      ? HVK_BUNDLE_ROWS_MANY_SPP
                                                              : HVK_BUNDLE_ROWS;
    return {x, y, x * (c.sample_lanes ? c.spp : 1u), rows};
}

uint32_t bundle_capacity(const hvk_config& c) {
    return c.bundle_capacity == 0 ? HVK_BUNDLE_CAPACITY : c.bundle_capacity;
}

SahMeasure sah_measure(const hvk_config& c) {
    if (c.bvh_sah != HVK_BVH_SAH_LIGHT) return {};
    return {HVK_BVH_SAH_LIGHT, {c.light_center[0], c.light_center[1], c.light_center[2], c.light_radius}};
}

void check_config(const hvk_config& c, const hvk_device_info& info) {
    auto bad = [](const std::string& what) { fail(HVK_ERROR_INVALID_ARGUMENT, what); };
    if (c.width == 0 || c.height == 0) bad("resolution must be at least 1x1");
    if (c.width > info.max_image_dimension_2d || c.height > info.max_image_dimension_2d)
        fail(HVK_ERROR_UNSUPPORTED, "resolution " + std::to_string(c.width) + "x" + std::to_string(c.height) +
                                        " exceeds the device's maxImageDimension2D " +
                                        std::to_string(info.max_image_dimension_2d));
    if (c.spp == 0 || c.spp > HVK_MAX_SPP) bad("spp must be in 1.." + std::to_string(HVK_MAX_SPP));
    for (const EnumField& e : kEnums)
        if (c.*e.field >= e.count) bad("unknown " + std::string(e.name) + " " + std::to_string(c.*e.field));
    if (c.skips & ~HVK_ALL_SKIPS) bad("unknown skip bits " + std::to_string(c.skips));
    if ((c.skips & HVK_SKIP_LIT) && (c.accel == HVK_ACCEL_NONE || c.accel == HVK_ACCEL_RAYQUERY))
        bad("the certainly-lit skip needs bounds to test: accel spheres, bvh or grid, not none or rayquery");
    if (c.accel == HVK_ACCEL_RAYQUERY && !info.ray_query)
        fail(HVK_ERROR_UNSUPPORTED, std::string(info.device_name) +
                                        " has no ray queries (VK_KHR_ray_query with VK_KHR_acceleration_structure)"
                                        "; --accel rayquery needs them");
    if (c.adaptive >= c.spp && c.adaptive != 0)
        bad("adaptive first round " + std::to_string(c.adaptive) + " must be below spp " + std::to_string(c.spp));
    if (c.sample_lanes && c.adaptive) bad("sample lanes and adaptive sampling do not combine");
    if (c.traversal == HVK_TRAVERSAL_BUNDLE) {
        if (c.accel != HVK_ACCEL_BVH) bad("bundle traversal walks the BVH: it needs accel bvh");
        if (c.sample_lanes) bad("bundle traversal and sample lanes do not combine");
        if ((info.subgroup_operations & kBundleSubgroupOps) != kBundleSubgroupOps)
            fail(HVK_ERROR_UNSUPPORTED,
                 "bundle traversal needs subgroup basic, vote, arithmetic and ballot operations in "
                 "compute shaders, which this device lacks");
    }
    if (c.bundle_rows > HVK_BUNDLE_MAX_ROWS)
        bad("bundle rows " + std::to_string(c.bundle_rows) + " exceed " + std::to_string(HVK_BUNDLE_MAX_ROWS));
    if (c.bundle_capacity > HVK_BUNDLE_MAX_CAPACITY)
        bad("bundle capacity " + std::to_string(c.bundle_capacity) + " exceeds " +
            std::to_string(HVK_BUNDLE_MAX_CAPACITY));
    const ShadowGroup g = shadow_group(c);
    const uint64_t invocations = uint64_t(g.lanes_x) * g.y;
    // Its walk reads nodes and its list through the subgroup's lanes (bundle.glsl): every lane of
    // every subgroup must run, so a workgroup must fill its subgroups.
    if (c.traversal == HVK_TRAVERSAL_BUNDLE && info.subgroup_size > 0 && invocations % info.subgroup_size != 0)
        fail(HVK_ERROR_UNSUPPORTED, "bundle traversal needs a shadow workgroup of a multiple of the subgroup size " +
                                        std::to_string(info.subgroup_size) + " invocations, not " +
                                        std::to_string(invocations));
    if (c.sample_lanes && invocations > HVK_LANE_SLOTS)
        bad("sample lanes: workgroup of " + std::to_string(invocations) + " invocations (pixels x spp) exceeds " +
            std::to_string(HVK_LANE_SLOTS) + "; lower spp or the workgroup shape");
    if ((c.shadow_group_x == 0) != (c.shadow_group_y == 0) || invocations > info.max_compute_work_group_invocations)
        bad("shadow workgroup " + std::to_string(c.shadow_group_x) + "x" + std::to_string(c.shadow_group_y) +
            " must be 0x0 or fit maxComputeWorkGroupInvocations " +
            std::to_string(info.max_compute_work_group_invocations));
    if (!finite3(c.eye) || !finite3(c.target) || !finite3(c.up) || !finite3(c.light_center))
        bad("camera/light not finite");
    if (!(c.fov_y_deg > 0.0f && c.fov_y_deg < 180.0f)) bad("fov_y_deg must be in (0, 180)");
    if (!(c.z_near > 0.0f && c.z_far > c.z_near && std::isfinite(c.z_far))) bad("need 0 < z_near < z_far");
    if (!(c.light_radius >= 0.0f && std::isfinite(c.light_radius))) bad("light radius must be finite and >= 0");
    if (!(c.shadow_offset >= 0.0f && std::isfinite(c.shadow_offset))) bad("shadow offset must be finite and >= 0");
    if (c.denoise != HVK_DENOISE_NONE && !(c.denoise_mu > 0.0f && std::isfinite(c.denoise_mu)))
        bad("denoise strength (mu) must be finite and > 0, got " + std::to_string(c.denoise_mu));
    for (const float v : {c.ambient, c.diffuse, c.specular, c.shininess})
        if (!(v >= 0.0f && std::isfinite(v))) bad("ambient, diffuse, specular and shininess must be finite and >= 0");
    check_map(c, info);
}

void check_loop_cap(const hvk_config& c, const SceneBuffers& s, bool skip_enclosure, uint32_t cap) {
    if (cap == 0 || c.accel == HVK_ACCEL_BVH || c.accel == HVK_ACCEL_RAYQUERY) return;
    // A grid walk's iterations depend on the ray (cells passed, objects each lists): no bound
    // short of every cell and reference, so a capped driver is refused outright.
    if (c.accel == HVK_ACCEL_GRID)
        fail(HVK_ERROR_UNSUPPORTED,
             "--accel grid needs a driver without a loop cap (this one silently ends every "
             "loop after " +
                 std::to_string(cap) + " iterations); use --accel bvh");
    const uint64_t skipped = skip_enclosure ? s.enclosure_triangles : 0;
    const uint64_t per_ray =
        c.accel == HVK_ACCEL_NONE ? s.triangle_count - skipped : s.object_count - (skip_enclosure ? 1 : 0);
    const char* what = c.accel == HVK_ACCEL_NONE ? "triangles" : "objects";
    auto refuse = [&](uint64_t iterations, const char* pass) {
        fail(HVK_ERROR_UNSUPPORTED, std::string(pass) + " needs at least " + std::to_string(iterations) +
                                        " loop iterations per invocation (" + what + "), past the driver's cap of " +
                                        std::to_string(cap) +
                                        " after which it silently ends every loop; use --accel bvh");
    };
    if (uint64_t(c.spp) * per_ray >= cap) refuse(uint64_t(c.spp) * per_ray, "the shadow pass");
    const uint64_t primary = c.accel == HVK_ACCEL_NONE ? s.triangle_count : s.object_count;
    if (c.primary == HVK_PRIMARY_RAY && primary >= cap) refuse(primary, "the primary-ray pass");
}

}  // namespace hvk
