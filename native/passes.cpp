#include "passes.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "check.hpp"
#include "pipelines.hpp"
#include "shaders.hpp"

namespace hvk {

namespace {
// Timestamp slots: before the first pass, then after each of the three passes.
constexpr uint32_t kTimestamps = 4;
constexpr uint32_t kLocalSize = 8;  // every compute pass runs 8x8 invocations per workgroup
constexpr uint32_t groups(uint32_t pixels, uint32_t local_size = kLocalSize) {
    return (pixels + local_size - 1) / local_size;
}

// The shadow pass's workgroup shape (hvk_config.shadow_group_*; 0 x 0 = 8 x 8).
uint32_t shadow_group_x(const hvk_config& c) { return c.shadow_group_x == 0 ? kLocalSize : c.shadow_group_x; }
// Invocations along x of one shadow workgroup: with sample lanes, spp per pixel.
uint32_t shadow_lanes_x(const hvk_config& c) { return shadow_group_x(c) * (c.sample_lanes ? c.spp : 1u); }
uint32_t shadow_group_y(const hvk_config& c) { return c.shadow_group_y == 0 ? kLocalSize : c.shadow_group_y; }

// Specialization constant ids, as declared in shadow.comp / primary.comp.
constexpr uint32_t kSpecSpp = 0, kSpecAccel = 1, kSpecCountTests = 2, kSpecSkipHorizon = 3, kSpecNodeFetch = 5,
                   kSpecGroupX = 6, kSpecGroupY = 7, kSpecSampler = 8, kSpecIntersect = 9, kSpecOrigin = 10,
                   kSpecStrataX = 11, kSpecAdaptive = 12, kSpecSampleLanes = 13, kSpecTriFetch = 14, kSpecSkipLit = 15;

// Stratified sampling's grid: the most square STRATA_X x (spp / STRATA_X) that tiles spp exactly.
uint32_t strata_x(uint32_t spp) {
    uint32_t x = 1;
    for (uint32_t d = 1; d * d <= spp; ++d)
        if (spp % d == 0) x = d;
    return x;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

bool finite3(const float* v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

void check_config(const hvk_config& c, const hvk_device_info& info) {
    auto bad = [](const std::string& what) { fail(HVK_ERROR_INVALID_ARGUMENT, what); };
    if (c.width == 0 || c.height == 0) bad("resolution must be at least 1x1");
    if (c.width > info.max_image_dimension_2d || c.height > info.max_image_dimension_2d)
        fail(HVK_ERROR_UNSUPPORTED, "resolution " + std::to_string(c.width) + "x" + std::to_string(c.height) +
                                        " exceeds the device's maxImageDimension2D " +
                                        std::to_string(info.max_image_dimension_2d));
    if (c.spp == 0 || c.spp > 65536) bad("spp must be in 1..65536");
    if (c.accel > HVK_ACCEL_BVH) bad("unknown accel mode " + std::to_string(c.accel));
    if (c.primary > HVK_PRIMARY_RAY) bad("unknown primary mode " + std::to_string(c.primary));
    if (c.skips & ~(HVK_SKIP_ENCLOSURE | HVK_SKIP_HORIZON | HVK_SKIP_LIT))
        bad("unknown skip bits " + std::to_string(c.skips));
    if ((c.skips & HVK_SKIP_LIT) && c.accel == HVK_ACCEL_NONE)
        bad("the certainly-lit skip needs bounds to test: accel spheres or bvh, not none");
    if (c.sampler > HVK_SAMPLER_SOBOL) bad("unknown sampler " + std::to_string(c.sampler));
    if (c.adaptive >= c.spp && c.adaptive != 0)
        bad("adaptive first round " + std::to_string(c.adaptive) + " must be below spp " + std::to_string(c.spp));
    if (c.intersect > HVK_INTERSECT_WATERTIGHT) bad("unknown intersect " + std::to_string(c.intersect));
    if (c.origin > HVK_ORIGIN_ULP) bad("unknown origin " + std::to_string(c.origin));
    if (c.bvh_node_fetch > HVK_FETCH_TEXEL) bad("unknown bvh_node_fetch " + std::to_string(c.bvh_node_fetch));
    if (c.triangle_fetch > HVK_FETCH_TEXEL) bad("unknown triangle_fetch " + std::to_string(c.triangle_fetch));
    if (c.sample_lanes > 1) bad("sample_lanes must be 0 or 1");
    if (c.sample_lanes && c.adaptive) bad("sample lanes and adaptive sampling do not combine");
    constexpr uint64_t kLaneSlots = 1024;  // shadow.comp's shared arrays
    if (c.sample_lanes && uint64_t(shadow_lanes_x(c)) * shadow_group_y(c) > kLaneSlots)
        bad("sample lanes: workgroup of " + std::to_string(uint64_t(shadow_lanes_x(c)) * shadow_group_y(c)) +
            " invocations (pixels x spp) exceeds 1024; lower spp or the workgroup shape");
    if ((c.shadow_group_x == 0) != (c.shadow_group_y == 0) ||
        uint64_t(shadow_lanes_x(c)) * shadow_group_y(c) > info.max_compute_work_group_invocations)
        bad("shadow workgroup " + std::to_string(c.shadow_group_x) + "x" + std::to_string(c.shadow_group_y) +
            " must be 0x0 or fit maxComputeWorkGroupInvocations " +
            std::to_string(info.max_compute_work_group_invocations));
    if (!finite3(c.eye) || !finite3(c.target) || !finite3(c.up) || !finite3(c.light_center))
        bad("camera/light not finite");
    if (!(c.fov_y_deg > 0.0f && c.fov_y_deg < 180.0f)) bad("fov_y_deg must be in (0, 180)");
    if (!(c.z_near > 0.0f && c.z_far > c.z_near && std::isfinite(c.z_far))) bad("need 0 < z_near < z_far");
    if (!(c.light_radius >= 0.0f && std::isfinite(c.light_radius))) bad("light radius must be finite and >= 0");
    if (!(c.shadow_offset >= 0.0f && std::isfinite(c.shadow_offset))) bad("shadow offset must be finite and >= 0");
}

struct Vec3d {
    double x, y, z;
};
Vec3d sub(Vec3d a, Vec3d b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
Vec3d cross(Vec3d a, Vec3d b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double dot(Vec3d a, Vec3d b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
Vec3d normalized(Vec3d a) {
    const double n = std::sqrt(dot(a, a));
    return {a.x / n, a.y / n, a.z / n};
}
Vec3d corner(const Vec4& v) { return {v.x, v.y, v.z}; }
Vec4 vec4(Vec3d a, double s = 1.0, float w = 0.0f) { return {float(a.x * s), float(a.y * s), float(a.z * s), w}; }

FrameParams frame_params(const hvk_config& c, const SceneBuffers& scene, bool skip_enclosure) {
    const Vec3d eye{c.eye[0], c.eye[1], c.eye[2]};
    const Vec3d forward = normalized(sub({c.target[0], c.target[1], c.target[2]}, eye));
    const Vec3d right0 = cross(forward, {c.up[0], c.up[1], c.up[2]});
    if (!(dot(right0, right0) > 0.0)) fail(HVK_ERROR_INVALID_ARGUMENT, "camera up is parallel to the view direction");
    const Vec3d right = normalized(right0);
    const Vec3d up = cross(right, forward);
    const double tan_half = std::tan(c.fov_y_deg * M_PI / 360.0);
    const double aspect = double(c.width) / double(c.height);

    // View: rows right, up, -forward (right-handed, camera looks down -z).
    const double view[4][4] = {{right.x, right.y, right.z, -dot(right, eye)},
                               {up.x, up.y, up.z, -dot(up, eye)},
                               {-forward.x, -forward.y, -forward.z, dot(forward, eye)},
                               {0, 0, 0, 1}};
    // Vulkan clip space: y points down (row 0 is the top row), depth 0 at z_near, 1 at z_far.
    const double n = c.z_near, f = c.z_far;
    const double proj[4][4] = {{1.0 / (tan_half * aspect), 0, 0, 0},
                               {0, -1.0 / tan_half, 0, 0},
                               {0, 0, f / (n - f), n * f / (n - f)},
                               {0, 0, -1, 0}};
    FrameParams p{};
    for (int col = 0; col < 4; ++col)
        for (int row = 0; row < 4; ++row) {
            double s = 0;
            for (int k = 0; k < 4; ++k) s += proj[row][k] * view[k][col];
            p.view_proj[col * 4 + row] = float(s);  // GLSL mat4 is column-major
        }
    p.eye = vec4(eye);
    p.cam_right = vec4(right, tan_half * aspect);
    p.cam_up = vec4(up, tan_half);
    p.cam_forward = vec4(forward);
    p.light = {c.light_center[0], c.light_center[1], c.light_center[2], c.light_radius};
    p.shading = {c.ambient, c.diffuse, c.specular, c.shininess};
    p.dims = {c.width, c.height, c.seed, scene.triangle_count};
    p.counts = {scene.object_count, skip_enclosure ? scene.enclosure_triangles : 0, scene.enclosure_triangles, 0};
    p.ray = {c.shadow_offset, scene.ulp_origin_offset, scene.ulp_origin_threshold, 0};
    return p;
}

void to_general_layout(VkCommandBuffer cmd, const std::vector<const Image*>& images) {
    std::vector<VkImageMemoryBarrier> barriers;
    for (const Image* img : images) {
        VkImageMemoryBarrier b{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
        b.srcAccessMask = 0;
        b.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT |
                          VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT;
        b.oldLayout = VK_IMAGE_LAYOUT_UNDEFINED;
        b.newLayout = VK_IMAGE_LAYOUT_GENERAL;
        b.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        b.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        b.image = img->image;
        b.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
        barriers.push_back(b);
    }
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, 0, 0, nullptr, 0,
                         nullptr, static_cast<uint32_t>(barriers.size()), barriers.data());
}

// Refuses configurations whose brute-force loops must run past the driver's loop cap (see
// hvk_device_info.loop_iteration_cap): their answer would be silently wrong. Only lower bounds
// are checked here; the counting pass detects the rest at run time.
void check_loop_cap(const hvk_config& c, const SceneBuffers& s, bool skip_enclosure, uint32_t cap) {
    if (cap == 0 || c.accel == HVK_ACCEL_BVH) return;
    const uint64_t skipped = skip_enclosure ? s.enclosure_triangles : 0;
    const uint64_t per_ray =
        c.accel == HVK_ACCEL_NONE ? s.triangle_count - skipped : s.object_count - (skip_enclosure ? 1 : 0);
    const char* what = c.accel == HVK_ACCEL_NONE ? "triangles" : "objects";
    auto refuse = [&](uint64_t iterations, const char* pass) {
        fail(HVK_ERROR_UNSUPPORTED, std::string(pass) + " needs at least " + std::to_string(iterations) +
                                        " loop iterations per invocation (" + what + "), past lavapipe's cap of " +
                                        std::to_string(cap) +
                                        " after which it silently ends every loop; use --accel bvh");
    };
    if (uint64_t(c.spp) * per_ray >= cap) refuse(uint64_t(c.spp) * per_ray, "the shadow pass");
    const uint64_t primary = c.accel == HVK_ACCEL_NONE ? s.triangle_count : s.object_count;
    if (c.primary == HVK_PRIMARY_RAY && primary >= cap) refuse(primary, "the primary-ray pass");
}

// Inward planes of the enclosure's faces, and whether the enclosure is convex: every one of its
// vertices must lie on the inner side of every face plane (within rounding).
void find_enclosure_planes(const std::vector<ShadowTriangle>& tris, uint32_t count, SceneBuffers& scene) {
    scene.enclosure_planes.clear();
    scene.enclosure_convex = false;
    if (count == 0) return;
    std::vector<Vec3d> verts;
    for (uint32_t i = 0; i < count; ++i) {
        verts.push_back(corner(tris[i].v0));
        verts.push_back(corner(tris[i].v1));
        verts.push_back(corner(tris[i].v2));
    }
    Vec3d centre{0, 0, 0};
    double scale = 0;
    for (const Vec3d& v : verts) {
        centre = {centre.x + v.x / verts.size(), centre.y + v.y / verts.size(), centre.z + v.z / verts.size()};
        scale = std::max({scale, std::fabs(v.x), std::fabs(v.y), std::fabs(v.z)});
    }
    for (uint32_t i = 0; i < count; ++i) {
        const Vec3d v0 = corner(tris[i].v0);
        Vec3d n = cross(sub(corner(tris[i].v1), v0), sub(corner(tris[i].v2), v0));
        if (!(dot(n, n) > 0)) return;  // a degenerate face: no plane, no proof
        n = normalized(n);
        double d = dot(n, v0);
        if (dot(n, centre) - d < 0) {
            n = {-n.x, -n.y, -n.z};
            d = -d;
        }
        for (const Vec3d& v : verts)
            if (dot(n, v) - d < -1e-6 * scale) return;  // a vertex outside this face's plane: not convex
        scene.enclosure_planes.push_back({n.x, n.y, n.z, d});
    }
    scene.enclosure_convex = true;
    // A surface point nearer a wall than the shadow offset could be pushed through it, and then
    // skipping that wall would change the answer: configure() compares the offset with this.
    scene.interior_clearance = std::numeric_limits<double>::infinity();
    for (size_t i = count; i < tris.size(); ++i) {
        const Vec3d v[3] = {corner(tris[i].v0), corner(tris[i].v1), corner(tris[i].v2)};
        for (const auto& pl : scene.enclosure_planes)
            for (const Vec3d& p : v)
                scene.interior_clearance =
                    std::min(scene.interior_clearance, pl[0] * p.x + pl[1] * p.y + pl[2] * p.z - pl[3]);
    }
}

// The ulp origin rule's absolute fallback (origin.glsl): coordinates below 1/32 of the scene's
// largest one move by ORIGIN_ULPS (256) ulps of that threshold times n, the offset the ulp rule
// itself gives there. Both scale with the scene, so a scaled scene gets a scaled offset.
void set_ulp_origin(float max_abs, SceneBuffers& scene) {
    constexpr float kOriginUlps = 256.0f;  // ORIGIN_ULPS in origin.glsl
    const float threshold = std::max(max_abs / 32.0f, std::numeric_limits<float>::min());
    const float ulp = std::nextafter(threshold, std::numeric_limits<float>::infinity()) - threshold;
    scene.ulp_origin_threshold = threshold;
    scene.ulp_origin_offset = kOriginUlps * ulp;
    // Each coordinate moves by at most 256 ulps of the largest: a length of at most twice that.
    const float top_ulp = std::nextafter(max_abs, std::numeric_limits<float>::infinity()) - max_abs;
    scene.ulp_origin_reach = 2.0 * kOriginUlps * double(top_ulp);
}

void memory_barrier(VkCommandBuffer cmd, VkPipelineStageFlags src_stage, VkAccessFlags src_access,
                    VkPipelineStageFlags dst_stage, VkAccessFlags dst_access) {
    VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    b.srcAccessMask = src_access;
    b.dstAccessMask = dst_access;
    vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 1, &b, 0, nullptr, 0, nullptr);
}
}  // namespace

struct FrameResources {
    hvk_config cfg{};
    Image position, normal, phong, ambient, depth, shadow, final_image;
    Buffer frame_ubo, test_counts;
    UniqueDescriptorPool descriptor_pool;
    VkDescriptorSet set = VK_NULL_HANDLE;  // freed with its pool
    UniqueFramebuffer framebuffer;
    UniquePipeline gbuffer_pipeline;  // raster graphics pipeline, or the primary-ray compute one
    UniquePipeline shadow_pipeline, composite_pipeline;
    UniquePipeline shadow_count_pipeline;  // created on first use: counting is not part of a timed frame
    UniqueQueryPool timestamps;
    UniqueFence fence;
    VkCommandBuffer cmd = VK_NULL_HANDLE;
    VkDevice device = VK_NULL_HANDLE;
    VkCommandPool pool = VK_NULL_HANDLE;
    bool rendered = false;
    bool skip_enclosure = false;  // HVK_SKIP_ENCLOSURE asked for and proven exact

    FrameResources() = default;
    FrameResources(const FrameResources&) = delete;
    FrameResources& operator=(const FrameResources&) = delete;
    ~FrameResources() {
        if (cmd != VK_NULL_HANDLE) vkFreeCommandBuffers(device, pool, 1, &cmd);
    }
};

std::vector<ShadowTriangle> shadow_triangles(const float* positions, uint32_t count) {
    std::vector<ShadowTriangle> out(count);
    for (uint32_t i = 0; i < count; ++i) {
        const float* p = positions + size_t(i) * 9;
        for (int k = 0; k < 9; ++k)
            if (!std::isfinite(p[k]))
                fail(HVK_ERROR_INVALID_ARGUMENT,
                     "triangle " + std::to_string(i) + " has a non-finite vertex coordinate");
        out[i] = {{p[0], p[1], p[2], 0.0f}, {p[3], p[4], p[5], 0.0f}, {p[6], p[7], p[8], 0.0f}};
    }
    return out;
}

namespace {
std::vector<Specialization> shadow_constants(const FrameResources& f, bool count_tests) {
    return {{kSpecSpp, f.cfg.spp},
            {kSpecAccel, f.cfg.accel},
            {kSpecCountTests, count_tests ? 1u : 0u},
            {kSpecSkipHorizon, (f.cfg.skips & HVK_SKIP_HORIZON) ? 1u : 0u},
            {kSpecSkipLit, (f.cfg.skips & HVK_SKIP_LIT) ? 1u : 0u},
            {kSpecNodeFetch, f.cfg.bvh_node_fetch},
            {kSpecGroupX, shadow_lanes_x(f.cfg)},
            {kSpecGroupY, shadow_group_y(f.cfg)},
            {kSpecSampler, f.cfg.sampler},
            {kSpecIntersect, f.cfg.intersect},
            {kSpecOrigin, f.cfg.origin},
            {kSpecStrataX, strata_x(f.cfg.spp)},
            {kSpecAdaptive, f.cfg.adaptive},
            {kSpecSampleLanes, f.cfg.sample_lanes},
            {kSpecTriFetch, f.cfg.triangle_fetch}};
}
}  // namespace

Renderer::Renderer(const Context& ctx)
    : ctx_(ctx),
      set_layout_(make_binding_table_layout(ctx)),
      pipeline_layout_(make_pipeline_layout(ctx, set_layout_)),
      render_pass_(make_gbuffer_render_pass(ctx)),
      empty_texels_(make_buffer(ctx, 64, VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT, false)),
      empty_texel_view_(make_texel_view(ctx, empty_texels_)) {}

Renderer::~Renderer() { vkDeviceWaitIdle(ctx_.device()); }

double Renderer::set_scene(const float* positions, const float* normals, const float* albedo, uint32_t triangle_count,
                           const float* spheres, const uint32_t* ranges, uint32_t object_count,
                           uint32_t enclosure_triangles) {
    const auto t0 = std::chrono::steady_clock::now();
    if (triangle_count == 0) fail(HVK_ERROR_INVALID_ARGUMENT, "scene has no triangles");
    if (object_count == 0) fail(HVK_ERROR_INVALID_ARGUMENT, "scene has no objects");
    if (positions == nullptr || normals == nullptr || albedo == nullptr || spheres == nullptr || ranges == nullptr)
        fail(HVK_ERROR_INVALID_ARGUMENT, "null scene array");
    uint32_t expected_first = 0;
    for (uint32_t k = 0; k < object_count; ++k) {
        if (ranges[2 * k] != expected_first || ranges[2 * k + 1] > triangle_count - expected_first)
            fail(HVK_ERROR_INVALID_ARGUMENT,
                 "object " + std::to_string(k) + ": triangle ranges must be contiguous and cover every triangle once");
        expected_first += ranges[2 * k + 1];
    }
    if (expected_first != triangle_count)
        fail(HVK_ERROR_INVALID_ARGUMENT, "object ranges cover " + std::to_string(expected_first) + " of " +
                                             std::to_string(triangle_count) + " triangles");

    if (enclosure_triangles != 0 && enclosure_triangles != ranges[1])
        fail(HVK_ERROR_INVALID_ARGUMENT,
             "the enclosure must be object 0, exactly: " + std::to_string(enclosure_triangles) +
                 " triangles vs object 0's " + std::to_string(ranges[1]));
    const VkDeviceSize triangle_bytes = VkDeviceSize(triangle_count) * sizeof(ShadowTriangle);
    if (triangle_bytes > ctx_.info().max_storage_buffer_range)
        fail(HVK_ERROR_UNSUPPORTED, std::to_string(triangle_count) + " triangles need " +
                                        std::to_string(triangle_bytes) +
                                        " bytes, above the device's maxStorageBufferRange " +
                                        std::to_string(ctx_.info().max_storage_buffer_range));

    std::vector<ShadowTriangle> triangles = shadow_triangles(positions, triangle_count);
    std::vector<RasterVertex> vertices(size_t(triangle_count) * 3);
    std::vector<TriShading> shading(triangle_count);
    float max_abs = 0.0f;
    for (uint32_t i = 0; i < triangle_count; ++i) {
        const float* p = positions + size_t(i) * 9;
        for (int k = 0; k < 9; ++k) max_abs = std::max(max_abs, std::fabs(p[k]));
        const float* n = normals + size_t(i) * 3;
        const float* a = albedo + size_t(i) * 3;
        for (int c = 0; c < 3; ++c)
            vertices[size_t(i) * 3 + c] = {
                {p[3 * c], p[3 * c + 1], p[3 * c + 2], 1.0f}, {n[0], n[1], n[2], 0.0f}, {a[0], a[1], a[2], 1.0f}};
        shading[i] = {{n[0], n[1], n[2], 0.0f}, {a[0], a[1], a[2], 1.0f}};
    }
    std::vector<Object> objects(object_count);
    for (uint32_t k = 0; k < object_count; ++k) {
        const float* s = spheres + size_t(k) * 4;
        if (!finite3(s) || !(s[3] >= 0.0f && std::isfinite(s[3])))
            fail(HVK_ERROR_INVALID_ARGUMENT, "object " + std::to_string(k) + " has a non-finite bounding sphere");
        // The cull must never reject a segment that hits the object, whatever float rounding does
        // in hit_sphere(): pad by a relative margin far above its error (a few ulps of the
        // largest coordinate involved).
        const float centre_mag = std::max({std::fabs(s[0]), std::fabs(s[1]), std::fabs(s[2])});
        const float pad = 1e-5f * (s[3] + std::max(centre_mag, max_abs));
        objects[k] = {{s[0], s[1], s[2], s[3] + pad}, {ranges[2 * k], ranges[2 * k + 1], 0, 0}};
    }

    frame_.reset();  // a configuration refers to the old scene's buffers
    auto scene = std::make_unique<SceneBuffers>();
    scene->vertices = make_uploaded_buffer(ctx_, vertices.data(), vertices.size() * sizeof(RasterVertex),
                                           VK_BUFFER_USAGE_VERTEX_BUFFER_BIT);
    scene->triangles =
        make_uploaded_buffer(ctx_, triangles.data(), triangle_bytes,
                             VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT);
    if (uint64_t(triangle_count) * 3 <= ctx_.info().max_texel_buffer_elements)  // else storage fetch only
        scene->triangle_texels = make_texel_view(ctx_, scene->triangles);
    scene->objects =
        make_uploaded_buffer(ctx_, objects.data(), objects.size() * sizeof(Object), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    scene->tri_shading = make_uploaded_buffer(ctx_, shading.data(), shading.size() * sizeof(TriShading),
                                              VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    scene->triangle_count = triangle_count;
    scene->object_count = object_count;
    scene->enclosure_triangles = enclosure_triangles;
    set_ulp_origin(max_abs, *scene);
    find_enclosure_planes(triangles, enclosure_triangles, *scene);
    scene->host_triangles = std::move(triangles);
    scene_ = std::move(scene);
    return ms_since(t0);
}

// The enclosure skip is exact only when both ends of every shadow segment are strictly inside
// the convex enclosure: the camera inside (so every visible point is inside or on it, and the
// normal offset moves it inside), the offset positive, every other surface farther than twice
// the offset from every wall (so no offset point leaves), and the whole light ball inside.
// The ulp rule always moves a point a positive distance along its normal (its largest normal
// component is at least 1/sqrt(3), so at least 147 ulps); its farthest reach stands in for the offset.
bool Renderer::enclosure_skip_exact(const hvk_config& cfg) const {
    const double offset = cfg.origin == HVK_ORIGIN_ULP ? scene_->ulp_origin_reach : double(cfg.shadow_offset);
    if (!(cfg.skips & HVK_SKIP_ENCLOSURE) || !scene_->enclosure_convex || !(offset > 0.0)) return false;
    if (!(scene_->interior_clearance > 2.0 * offset)) return false;
    for (const auto& pl : scene_->enclosure_planes) {
        const double eye = pl[0] * cfg.eye[0] + pl[1] * cfg.eye[1] + pl[2] * cfg.eye[2] - pl[3];
        const double light =
            pl[0] * cfg.light_center[0] + pl[1] * cfg.light_center[1] + pl[2] * cfg.light_center[2] - pl[3];
        if (!(eye > 0.0) || !(light > double(cfg.light_radius) * (1.0 + 1e-6) + offset)) return false;
    }
    return true;
}

// 64-bit content hash of the triangles a BVH is built from (splitmix64 steps over 8-byte words):
// a small fraction of a build's time, and a BVH is only reused for bytes that hash alike.
uint64_t content_hash(const std::vector<ShadowTriangle>& tris, uint32_t enclosure_triangles) {
    auto mix = [](uint64_t h, uint64_t v) {
        h ^= v + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
        h ^= h >> 30;
        h *= 0xbf58476d1ce4e5b9ull;
        h ^= h >> 27;
        h *= 0x94d049bb133111ebull;
        return h ^ (h >> 31);
    };
    uint64_t h = mix(tris.size(), enclosure_triangles);
    const auto* bytes = reinterpret_cast<const unsigned char*>(tris.data());
    const size_t n = tris.size() * sizeof(ShadowTriangle);
    for (size_t i = 0; i + 8 <= n; i += 8) {
        uint64_t word;
        std::memcpy(&word, bytes + i, 8);
        h = mix(h, word);
    }
    return h;
}

std::shared_ptr<const Bvh> BvhCache::find(uint64_t hash) const {
    for (const auto& [key, bvh] : entries_)
        if (key == hash) return bvh;
    return nullptr;
}

void BvhCache::add(uint64_t hash, std::shared_ptr<const Bvh> bvh) {
    if (entries_.size() == kEntries) entries_.erase(entries_.begin());
    entries_.emplace_back(hash, std::move(bvh));
}

void Renderer::ensure_bvh() {
    SceneBuffers& s = *scene_;
    if (s.bvh) return;
    const uint64_t hash = content_hash(s.host_triangles, s.enclosure_triangles);
    std::shared_ptr<const Bvh> cached = bvh_cache_.find(hash);
    const bool reused = cached != nullptr;
    if (!reused) {
        cached = std::make_shared<const Bvh>(
            build_bvh(s.host_triangles, s.enclosure_triangles, s.triangle_count - s.enclosure_triangles));
        bvh_cache_.add(hash, cached);
    }
    const Bvh& bvh = *cached;
    // Triangles in leaf order behind the enclosure's, which stay in place (trace.glsl tests them).
    std::vector<ShadowTriangle> ordered(s.host_triangles.begin(), s.host_triangles.begin() + s.enclosure_triangles);
    std::vector<uint32_t> ids(s.enclosure_triangles);
    for (uint32_t i = 0; i < s.enclosure_triangles; ++i) ids[i] = i;
    for (uint32_t t : bvh.order) {
        ordered.push_back(s.host_triangles[t]);
        ids.push_back(t);
    }
    auto buffers = std::make_unique<SceneBuffers::BvhBuffers>();
    buffers->nodes =
        make_uploaded_buffer(ctx_, bvh.nodes.data(), bvh.nodes.size() * sizeof(BvhNode),
                             VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT);
    if (uint64_t(bvh.nodes.size()) * 4 <= ctx_.info().max_texel_buffer_elements)  // else storage fetch only
        buffers->node_texels = make_texel_view(ctx_, buffers->nodes);
    buffers->triangles =
        make_uploaded_buffer(ctx_, ordered.data(), ordered.size() * sizeof(ShadowTriangle),
                             VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT);
    if (uint64_t(ordered.size()) * 3 <= ctx_.info().max_texel_buffer_elements)
        buffers->triangle_texels = make_texel_view(ctx_, buffers->triangles);
    buffers->ids =
        make_uploaded_buffer(ctx_, ids.data(), ids.size() * sizeof(uint32_t), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    buffers->stats = bvh.stats;
    buffers->reused = reused;
    s.bvh = std::move(buffers);
}

hvk_scene_stats Renderer::scene_stats() const {
    hvk_scene_stats out{};
    if (scene_) {
        out.enclosure_triangles = scene_->enclosure_triangles;
        if (scene_->bvh) {
            const BvhStats& b = scene_->bvh->stats;
            out.bvh_build_ms = b.build_ms;
            out.bvh_nodes = b.nodes;
            out.bvh_leaves = b.leaves;
            out.bvh_depth = b.depth;
            out.bvh_bytes = b.bytes;
            out.bvh_reused = scene_->bvh->reused ? 1u : 0u;
        }
    }
    out.enclosure_skip_applied = frame_ && frame_->skip_enclosure ? 1u : 0u;
    out.device_bytes = ctx_.allocated_bytes();
    out.device_peak_bytes = ctx_.peak_bytes();
    return out;
}

double Renderer::configure(const hvk_config& cfg) {
    if (!scene_) fail(HVK_ERROR_INVALID_ARGUMENT, "configure before set_scene");
    check_config(cfg, ctx_.info());
    const bool skip_enclosure = enclosure_skip_exact(cfg);
    check_loop_cap(cfg, *scene_, skip_enclosure, ctx_.info().loop_iteration_cap);
    const FrameParams params = frame_params(cfg, *scene_, skip_enclosure);

    // Refuse before allocating when the images alone cannot fit (an absurd resolution).
    const uint64_t pixels = uint64_t(cfg.width) * cfg.height;
    const uint64_t image_bytes = pixels * (kGBufferTargets * 16 + 4 + 4 + 4 + 4);
    if (ctx_.info().device_local_heap_bytes != 0 && image_bytes > ctx_.info().device_local_heap_bytes)
        fail(HVK_ERROR_UNSUPPORTED, "resolution " + std::to_string(cfg.width) + "x" + std::to_string(cfg.height) +
                                        " needs " + std::to_string(image_bytes >> 20) + " MiB of images, above the " +
                                        std::to_string(ctx_.info().device_local_heap_bytes >> 20) + " MiB device heap");

    frame_.reset();
    if (cfg.accel == HVK_ACCEL_BVH) {
        ensure_bvh();
        const uint64_t texels = uint64_t(scene_->bvh->stats.nodes) * 4;
        if (cfg.bvh_node_fetch == HVK_FETCH_TEXEL && texels > ctx_.info().max_texel_buffer_elements)
            fail(HVK_ERROR_UNSUPPORTED, "BVH of " + std::to_string(texels) + " texels exceeds maxTexelBufferElements " +
                                            std::to_string(ctx_.info().max_texel_buffer_elements) +
                                            "; read nodes from a storage buffer instead");
    }
    const bool bvh = cfg.accel == HVK_ACCEL_BVH;
    if (cfg.triangle_fetch == HVK_FETCH_TEXEL &&
        (bvh ? scene_->bvh->triangle_texels : scene_->triangle_texels) == VK_NULL_HANDLE)
        fail(HVK_ERROR_UNSUPPORTED, "the scene's triangles exceed maxTexelBufferElements " +
                                        std::to_string(ctx_.info().max_texel_buffer_elements) +
                                        "; read triangles from a storage buffer instead");
    auto f = std::make_unique<FrameResources>();
    f->cfg = cfg;
    f->skip_enclosure = skip_enclosure;
    f->device = ctx_.device();
    f->pool = ctx_.command_pool();
    const bool raster = cfg.primary == HVK_PRIMARY_RASTER;
    const uint32_t w = cfg.width, h = cfg.height;
    const VkImageUsageFlags gbuffer_usage = VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT |
                                            (raster ? VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT : 0);
    f->position = make_image(ctx_, w, h, kGBufferFormat, 16, gbuffer_usage, VK_IMAGE_ASPECT_COLOR_BIT);
    f->normal = make_image(ctx_, w, h, kGBufferFormat, 16, gbuffer_usage, VK_IMAGE_ASPECT_COLOR_BIT);
    f->phong = make_image(ctx_, w, h, kGBufferFormat, 16, gbuffer_usage, VK_IMAGE_ASPECT_COLOR_BIT);
    f->ambient = make_image(ctx_, w, h, kGBufferFormat, 16, gbuffer_usage, VK_IMAGE_ASPECT_COLOR_BIT);
    const VkImageUsageFlags out_usage = VK_IMAGE_USAGE_STORAGE_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
    f->shadow = make_image(ctx_, w, h, VK_FORMAT_R32_SFLOAT, 4, out_usage, VK_IMAGE_ASPECT_COLOR_BIT);
    f->final_image = make_image(ctx_, w, h, VK_FORMAT_R8G8B8A8_UNORM, 4, out_usage, VK_IMAGE_ASPECT_COLOR_BIT);
    if (raster)
        f->depth = make_image(ctx_, w, h, kDepthFormat, 4, VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT,
                              VK_IMAGE_ASPECT_DEPTH_BIT);
    f->frame_ubo = make_buffer(ctx_, sizeof(FrameParams), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT, true);
    std::memcpy(f->frame_ubo.mapped, &params, sizeof params);
    f->test_counts = make_buffer(ctx_, pixels * sizeof(uint32_t),
                                 VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT, false);
    ctx_.run_once([&](VkCommandBuffer cmd) {
        to_general_layout(cmd, {&f->position, &f->normal, &f->phong, &f->ambient, &f->shadow, &f->final_image});
    });

    // Descriptors: one set holds the whole binding table.
    std::array<VkDescriptorPoolSize, 4> sizes{{{VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER, 1},
                                               {VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, 1},
                                               {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, 6},
                                               {VK_DESCRIPTOR_TYPE_STORAGE_IMAGE, 6}}};
    VkDescriptorPoolCreateInfo pool_info{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
    pool_info.maxSets = 1;
    pool_info.poolSizeCount = static_cast<uint32_t>(sizes.size());
    pool_info.pPoolSizes = sizes.data();
    VkDescriptorPool pool = VK_NULL_HANDLE;
    VK_CHECK(vkCreateDescriptorPool(ctx_.device(), &pool_info, nullptr, &pool));
    f->descriptor_pool = UniqueDescriptorPool(ctx_.device(), pool);
    VkDescriptorSetLayout layout = set_layout_;
    VkDescriptorSetAllocateInfo set_info{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
    set_info.descriptorPool = pool;
    set_info.descriptorSetCount = 1;
    set_info.pSetLayouts = &layout;
    VK_CHECK(vkAllocateDescriptorSets(ctx_.device(), &set_info, &f->set));

    std::array<VkDescriptorBufferInfo, kBindingCount> buffer_infos{};
    std::array<VkDescriptorImageInfo, kBindingCount> image_infos{};
    std::array<VkWriteDescriptorSet, kBindingCount> writes{};
    auto buffer_of = [&](uint32_t b) -> const Buffer& {
        switch (b) {
            case kFrame: return f->frame_ubo;
            case kTriangles: return bvh ? scene_->bvh->triangles : scene_->triangles;
            // Without a BVH these bindings are never read; any buffer keeps the table complete.
            case kBvhNodes: return bvh ? scene_->bvh->nodes : scene_->objects;
            case kBvhIds: return bvh ? scene_->bvh->ids : scene_->objects;
            case kObjects: return scene_->objects;
            case kTestCounts: return f->test_counts;
            default: return scene_->tri_shading;
        }
    };
    auto image_of = [&](uint32_t b) -> const Image& {
        switch (b) {
            case kPosition: return f->position;
            case kNormal: return f->normal;
            case kShadow: return f->shadow;
            case kPhong: return f->phong;
            case kAmbient: return f->ambient;
            default: return f->final_image;
        }
    };
    const VkBufferView node_texels =
        bvh && scene_->bvh->node_texels != VK_NULL_HANDLE ? scene_->bvh->node_texels.get() : empty_texel_view_.get();
    const VkBufferView& tri_view = bvh ? scene_->bvh->triangle_texels : scene_->triangle_texels;
    const VkBufferView tri_texels = tri_view != VK_NULL_HANDLE ? tri_view : empty_texel_view_.get();
    for (uint32_t b = 0; b < kBindingCount; ++b) {
        writes[b] = {VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
        writes[b].dstSet = f->set;
        writes[b].dstBinding = b;
        writes[b].descriptorCount = 1;
        writes[b].descriptorType = binding_type(b);
        if (writes[b].descriptorType == VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER) {
            writes[b].pTexelBufferView = b == kTriTexels ? &tri_texels : &node_texels;
        } else if (writes[b].descriptorType == VK_DESCRIPTOR_TYPE_STORAGE_IMAGE) {
            image_infos[b] = {VK_NULL_HANDLE, image_of(b).view, VK_IMAGE_LAYOUT_GENERAL};
            writes[b].pImageInfo = &image_infos[b];
        } else {
            buffer_infos[b] = {buffer_of(b).buffer, 0, VK_WHOLE_SIZE};
            writes[b].pBufferInfo = &buffer_infos[b];
        }
    }
    vkUpdateDescriptorSets(ctx_.device(), kBindingCount, writes.data(), 0, nullptr);

    if (raster) {
        std::array<VkImageView, kGBufferTargets + 1> views{f->position.view, f->normal.view, f->phong.view,
                                                           f->ambient.view, f->depth.view};
        VkFramebufferCreateInfo fb{VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO};
        fb.renderPass = render_pass_;
        fb.attachmentCount = static_cast<uint32_t>(views.size());
        fb.pAttachments = views.data();
        fb.width = w;
        fb.height = h;
        fb.layers = 1;
        VkFramebuffer framebuffer = VK_NULL_HANDLE;
        VK_CHECK(vkCreateFramebuffer(ctx_.device(), &fb, nullptr, &framebuffer));
        f->framebuffer = UniqueFramebuffer(ctx_.device(), framebuffer);
    }

    VkQueryPoolCreateInfo query{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
    query.queryType = VK_QUERY_TYPE_TIMESTAMP;
    query.queryCount = kTimestamps;
    VkQueryPool query_pool = VK_NULL_HANDLE;
    VK_CHECK(vkCreateQueryPool(ctx_.device(), &query, nullptr, &query_pool));
    f->timestamps = UniqueQueryPool(ctx_.device(), query_pool);
    VkFenceCreateInfo fence_info{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
    VkFence fence = VK_NULL_HANDLE;
    VK_CHECK(vkCreateFence(ctx_.device(), &fence_info, nullptr, &fence));
    f->fence = UniqueFence(ctx_.device(), fence);

    // Pipeline creation is timed on its own: lavapipe JIT-compiles every shader here.
    const auto t0 = std::chrono::steady_clock::now();
    f->gbuffer_pipeline =
        raster ? make_raster_pipeline(ctx_, pipeline_layout_, render_pass_)
               : make_compute_pipeline(ctx_, pipeline_layout_, primary_comp_spirv(ctx_.info().shader_float64 != 0),
                                       {{kSpecAccel, cfg.accel},
                                        {kSpecNodeFetch, cfg.bvh_node_fetch},
                                        {kSpecIntersect, cfg.intersect},
                                        {kSpecTriFetch, cfg.triangle_fetch}});
    f->shadow_pipeline = make_compute_pipeline(
        ctx_, pipeline_layout_, shadow_comp_spirv(ctx_.info().shader_float64 != 0), shadow_constants(*f, false));
    f->composite_pipeline = make_compute_pipeline(ctx_, pipeline_layout_, composite_comp_spirv(), {});
    const double pipeline_ms = ms_since(t0);

    VkCommandBufferAllocateInfo alloc{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    alloc.commandPool = ctx_.command_pool();
    alloc.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    alloc.commandBufferCount = 1;
    VK_CHECK(vkAllocateCommandBuffers(ctx_.device(), &alloc, &f->cmd));
    record(*f);
    frame_ = std::move(f);
    return pipeline_ms;
}

void Renderer::record(FrameResources& f) const {
    const uint32_t groups_x = groups(f.cfg.width), groups_y = groups(f.cfg.height);
    VkCommandBuffer cmd = f.cmd;
    VkCommandBufferBeginInfo begin{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
    VK_CHECK(vkBeginCommandBuffer(cmd, &begin));
    vkCmdResetQueryPool(cmd, f.timestamps, 0, kTimestamps);
    // The previous frame (or a read-back) may still be reading or writing the images this frame
    // writes: order all of it before this frame's first pass.
    memory_barrier(cmd,
                   VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT |
                       VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
                   VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT,
                   VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
                   VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT);
    vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, f.timestamps, 0);

    // Pass 1: G-buffer, by raster or by primary rays.
    if (f.cfg.primary == HVK_PRIMARY_RASTER) {
        std::array<VkClearValue, kGBufferTargets + 1> clears{};
        clears[kGBufferTargets].depthStencil = {1.0f, 0};
        VkRenderPassBeginInfo rp{VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO};
        rp.renderPass = render_pass_;
        rp.framebuffer = f.framebuffer;
        rp.renderArea = {{0, 0}, {f.cfg.width, f.cfg.height}};
        rp.clearValueCount = static_cast<uint32_t>(clears.size());
        rp.pClearValues = clears.data();
        vkCmdBeginRenderPass(cmd, &rp, VK_SUBPASS_CONTENTS_INLINE);
        VkViewport viewport{0.0f, 0.0f, float(f.cfg.width), float(f.cfg.height), 0.0f, 1.0f};
        VkRect2D scissor{{0, 0}, {f.cfg.width, f.cfg.height}};
        vkCmdSetViewport(cmd, 0, 1, &viewport);
        vkCmdSetScissor(cmd, 0, 1, &scissor);
        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, f.gbuffer_pipeline);
        vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipeline_layout_, 0, 1, &f.set, 0, nullptr);
        VkDeviceSize offset = 0;
        VkBuffer vb = scene_->vertices.buffer;
        vkCmdBindVertexBuffers(cmd, 0, 1, &vb, &offset);
        vkCmdDraw(cmd, scene_->triangle_count * 3, 1, 0, 0);
        vkCmdEndRenderPass(cmd);
    } else {
        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, f.gbuffer_pipeline);
        vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_layout_, 0, 1, &f.set, 0, nullptr);
        vkCmdDispatch(cmd, groups_x, groups_y, 1);
    }
    vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, f.timestamps, 1);
    memory_barrier(cmd, VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT | VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                   VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT | VK_ACCESS_SHADER_WRITE_BIT,
                   VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT);

    // Pass 2: shadow rays.
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, f.shadow_pipeline);
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_layout_, 0, 1, &f.set, 0, nullptr);
    vkCmdDispatch(cmd, groups(f.cfg.width, shadow_group_x(f.cfg)), groups(f.cfg.height, shadow_group_y(f.cfg)), 1);
    vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, f.timestamps, 2);
    memory_barrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                   VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT);

    // Pass 3: composite.
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, f.composite_pipeline);
    vkCmdDispatch(cmd, groups_x, groups_y, 1);
    vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, f.timestamps, 3);
    VK_CHECK(vkEndCommandBuffer(cmd));
}

void Renderer::render(uint32_t frames, hvk_frame_timing* timings) {
    if (!frame_) fail(HVK_ERROR_INVALID_ARGUMENT, "render before configure");
    FrameResources& f = *frame_;
    const uint32_t valid_bits = ctx_.info().timestamp_valid_bits;
    const uint64_t mask = valid_bits >= 64 ? ~0ull : ((1ull << valid_bits) - 1);
    const double ns = ctx_.info().timestamp_period_ns;
    VkFence fence = f.fence;
    for (uint32_t i = 0; i < frames; ++i) {
        VkSubmitInfo submit{VK_STRUCTURE_TYPE_SUBMIT_INFO};
        submit.commandBufferCount = 1;
        submit.pCommandBuffers = &f.cmd;
        VK_CHECK(vkResetFences(ctx_.device(), 1, &fence));
        const auto t0 = std::chrono::steady_clock::now();
        VK_CHECK(vkQueueSubmit(ctx_.queue(), 1, &submit, fence));
        VK_CHECK(vkWaitForFences(ctx_.device(), 1, &fence, VK_TRUE, UINT64_MAX));
        const double wall = ms_since(t0);
        f.rendered = true;
        std::array<uint64_t, kTimestamps> t{};
        VK_CHECK(vkGetQueryPoolResults(ctx_.device(), f.timestamps, 0, kTimestamps, sizeof t, t.data(),
                                       sizeof(uint64_t), VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT));
        auto span_ms = [&](uint32_t a, uint32_t b) { return double((t[b] - t[a]) & mask) * ns * 1e-6; };
        if (timings != nullptr) timings[i] = {span_ms(0, 1), span_ms(1, 2), span_ms(2, 3), span_ms(0, 3), wall};
    }
}

const FrameResources& Renderer::rendered_frame() const {
    if (!frame_ || !frame_->rendered) fail(HVK_ERROR_INVALID_ARGUMENT, "no frame rendered yet");
    return *frame_;
}

void Renderer::count_tests(uint64_t* triangle_tests, uint64_t* shadow_rays, uint64_t* rays_cast,
                           uint64_t* truncated_pixels) {
    rendered_frame();
    FrameResources& f = *frame_;
    if (!f.shadow_count_pipeline)
        f.shadow_count_pipeline = make_compute_pipeline(
            ctx_, pipeline_layout_, shadow_comp_spirv(ctx_.info().shader_float64 != 0), shadow_constants(f, true));
    ctx_.run_once([&](VkCommandBuffer cmd) {
        memory_barrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                       VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                       VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT);
        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, f.shadow_count_pipeline);
        vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_layout_, 0, 1, &f.set, 0, nullptr);
        vkCmdDispatch(cmd, groups(f.cfg.width, shadow_group_x(f.cfg)), groups(f.cfg.height, shadow_group_y(f.cfg)), 1);
    });
    const size_t pixels = size_t(f.cfg.width) * f.cfg.height;
    std::vector<uint32_t> counts(f.test_counts.size / sizeof(uint32_t));
    read_buffer(ctx_, f.test_counts, counts.data());
    std::vector<float> position(pixels * 4);
    read_image(ctx_, f.position, position.data());
    uint64_t tests = 0, surfaces = 0, answered = 0, truncated = 0, stopped = 0;
    for (size_t i = 0; i < pixels; ++i) {  // the bits as shadow.comp packs them
        tests += counts[i] & 0x1fffffffu;
        stopped += (counts[i] >> 29) & 1u;
        answered += (counts[i] >> 30) & 1u;  // by a skip, without rays
        truncated += counts[i] >> 31;
        surfaces += position[4 * i + 3] != 0.0f;
    }
    *triangle_tests = tests;
    *truncated_pixels = truncated;
    *shadow_rays = surfaces * f.cfg.spp;  // pixel samples with a surface (effective rays)
    *rays_cast = (surfaces - answered) * f.cfg.spp - stopped * (f.cfg.spp - f.cfg.adaptive);
}

void Renderer::read_shadow(float* out) const { read_image(ctx_, rendered_frame().shadow, out); }

void Renderer::read_gbuffer(float* position, float* normal) const {
    const FrameResources& f = rendered_frame();
    read_image(ctx_, f.position, position);
    read_image(ctx_, f.normal, normal);
}

void Renderer::read_shading(float* phong, float* ambient) const {
    const FrameResources& f = rendered_frame();
    read_image(ctx_, f.phong, phong);
    read_image(ctx_, f.ambient, ambient);
}

void Renderer::read_final(uint8_t* rgba) const { read_image(ctx_, rendered_frame().final_image, rgba); }

}  // namespace hvk
