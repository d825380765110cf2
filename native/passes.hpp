// The frame: raster (or primary-ray) pass -> shadow pass -> composite pass, recorded once per
// configuration into one command buffer and submitted per frame, with a timestamp between passes.
#pragma once
#include <vulkan/vulkan.h>

#include <array>
#include <memory>
#include <vector>

#include "buffers.hpp"
#include "bvh.hpp"
#include "context.hpp"
#include "hybridvk.h"
#include "layouts.hpp"

namespace hvk {

// Scene data on the device. The shadow pass binds `triangles` and `objects` only.
struct SceneBuffers {
    Buffer vertices;                   // RasterVertex per corner: raster pass input
    Buffer triangles;                  // ShadowTriangle per triangle: positions for every ray test
    UniqueBufferView triangle_texels;  // the same, as RGBA32F texels (HVK_FETCH_TEXEL), if they fit
    Buffer objects;                    // Object per object: bounding spheres and triangle ranges
    Buffer tri_shading;                // TriShading per triangle: primary-ray shading at the hit
    uint32_t triangle_count = 0;
    uint32_t object_count = 0;

    // The enclosure (object 0, the room) and whether it is convex: the planes of its faces,
    // oriented inward (n.x - d >= 0 inside), in float64.
    uint32_t enclosure_triangles = 0;
    bool enclosure_convex = false;
    double interior_clearance = 0;  // least distance of any other vertex to an enclosure plane
    std::vector<std::array<double, 4>> enclosure_planes;

    // The ulp origin rule's absolute fallback (frame.ray.yz, origin.glsl) and the farthest that
    // rule can move an origin, all from the scene's largest coordinate.
    float ulp_origin_offset = 0, ulp_origin_threshold = 0;
    double ulp_origin_reach = 0;

    // Built at the first --accel bvh configuration and kept for the scene's lifetime; a scene
    // with the same triangles (same content hash) as a recent one reuses its host BVH.
    std::vector<ShadowTriangle> host_triangles;
    struct BvhBuffers {
        Buffer nodes, triangles, ids;
        UniqueBufferView node_texels, triangle_texels;
        BvhStats stats;
        bool reused = false;  // taken from the renderer's cache rather than built for this scene
    };
    std::unique_ptr<BvhBuffers> bvh;
};

// Host BVHs of recent scenes by content hash, so that uploading the same geometry again (a
// sweep that revisits a scene, a user re-rendering) skips the build. Small: a BVH is ~100 bytes
// per triangle on the host.
class BvhCache {
 public:
    std::shared_ptr<const Bvh> find(uint64_t hash) const;
    void add(uint64_t hash, std::shared_ptr<const Bvh> bvh);

 private:
    static constexpr size_t kEntries = 4;
    std::vector<std::pair<uint64_t, std::shared_ptr<const Bvh>>> entries_;  // most recent last
};

// Positions (count, 3 corners, xyz) as v0/v1/v2 records; a non-finite coordinate is refused,
// naming its triangle.
std::vector<ShadowTriangle> shadow_triangles(const float* positions, uint32_t count);

// Everything that depends on one configuration (resolution, spp, modes, camera).
struct FrameResources;

class Renderer {
 public:
    explicit Renderer(const Context& ctx);
    ~Renderer();
    Renderer(const Renderer&) = delete;
    Renderer& operator=(const Renderer&) = delete;

    double set_scene(const float* positions, const float* normals, const float* albedo, uint32_t triangle_count,
                     const float* spheres, const uint32_t* ranges, uint32_t object_count, uint32_t enclosure_triangles);
    hvk_scene_stats scene_stats() const;
    double configure(const hvk_config& cfg);
    void render(uint32_t frames, hvk_frame_timing* timings);
    void count_tests(uint64_t* triangle_tests, uint64_t* shadow_rays, uint64_t* rays_cast, uint64_t* truncated_pixels);
    void read_shadow(float* out) const;
    void read_gbuffer(float* position, float* normal) const;
    void read_shading(float* phong, float* ambient) const;
    void read_final(uint8_t* rgba) const;

 private:
    const FrameResources& rendered_frame() const;
    void record(FrameResources& f) const;
    void ensure_bvh();
    bool enclosure_skip_exact(const hvk_config& cfg) const;

    const Context& ctx_;
    UniqueDescriptorSetLayout set_layout_;
    UniquePipelineLayout pipeline_layout_;
    UniqueRenderPass render_pass_;
    Buffer empty_texels_;  // bound at kBvhTexels when there is no BVH: the table stays complete
    UniqueBufferView empty_texel_view_;
    std::unique_ptr<SceneBuffers> scene_;
    std::unique_ptr<FrameResources> frame_;
    BvhCache bvh_cache_;
};

}  // namespace hvk
