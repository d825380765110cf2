// The scene on the device: what hvk_set_scene uploads, checked, plus what the host derives from it
// once (the enclosure's planes, the ulp origin rule's constants) and, at the first --accel bvh
// configuration, the BVH (and at the first --accel grid one, the grid).
#pragma once
#include <array>
#include <memory>
#include <vector>

#include "accel_structure.hpp"
#include "backfaces.hpp"
#include "buffers.hpp"
#include "bvh.hpp"
#include "context.hpp"
#include "grid.hpp"
#include "layouts.hpp"
#include "raster_geometry.hpp"

namespace hvk {

struct SceneBuffers {
    // Distinct RasterVertex records and, per triangle corner, its record, on the host: the raster
    // pass draws its own copy in its draw order (raster_geometry.hpp).
    std::vector<RasterVertex> host_vertices;
    std::vector<uint32_t> host_corner_vertex;
    Buffer map_vertices;               // the records on the device for the shadow map's draws (ensure_map_vertices)
    Buffer triangles;                  // ShadowTriangle per triangle: positions for every ray test
    UniqueBufferView triangle_texels;  // the same as RGBA32F texels (HVK_FETCH_TEXEL)
    bool triangle_texels_whole = false;
    Buffer objects;      // Object per object: bounding spheres and triangle ranges
    Buffer tri_shading;  // TriShading per triangle: primary-ray shading at the hit
    uint32_t triangle_count = 0;
    uint32_t object_count = 0;

    // The enclosure (object 0, the room) and whether it is convex (enclosure.hpp).
    uint32_t enclosure_triangles = 0;
    bool enclosure_convex = false;
    double interior_clearance = 0;                        // least distance of any other vertex to an enclosure plane
    std::vector<std::array<double, 4>> enclosure_planes;  // inward: n.x - d >= 0 inside, float64

    // Whether the meshes (every triangle but the enclosure's) are closed and face outward, and
    // their bounds (backfaces.hpp).
    MeshClosure meshes;

    // The ulp origin rule's absolute fallback (frame.ray.yz, origin.glsl) and the farthest that
    // rule can move an origin, all from the scene's largest coordinate.
    float ulp_origin_offset = 0, ulp_origin_threshold = 0;
    double ulp_origin_reach = 0;

    std::vector<ShadowTriangle> host_triangles;  // kept for the BVH build
    std::vector<Object> host_objects;            // kept for the shadow map's per-face culling
    struct BvhBuffers {
        Buffer nodes, triangles, ids;
        std::vector<uint32_t> host_ids;  // the ids buffer's contents: leaf position -> scene triangle
        UniqueBufferView node_texels, triangle_texels;
        bool node_texels_whole = false, triangle_texels_whole = false;
        BvhStats stats;
        bool reused = false;                    // taken from the renderer's cache rather than built for this scene
        BvhRecipe recipe;                       // what the tree was built for (bvh.hpp)
        std::shared_ptr<const Bvh> host;        // the built tree, threaded again for another light
        std::array<float, 3> threaded_light{};  // the light `nodes` are threaded for (bvh_thread.hpp)
        bool threaded = false;
    };
    RasterGeometry raster;                          // raster_geometry.hpp ensure_raster_geometry
    std::unique_ptr<BvhBuffers> bvh;                // bvh_cache.hpp ensure_bvh
    std::unique_ptr<RayQueryStructures> ray_query;  // accel_structure.hpp ensure_ray_query
    std::unique_ptr<GridBuffers> grid;              // grid.hpp ensure_grid
};

// The triangles the ray passes test under `accel` (HVK_ACCEL_*): the BVH's or the grid's own copy,
// in its order, where that mode made one (ensure_bvh, ensure_grid), else the scene's.
struct RayTriangles {
    VkBuffer buffer;
    VkBufferView texels;
    bool texels_whole;  // the texel view spans every triangle (maxTexelBufferElements)
};
RayTriangles ray_triangles(const SceneBuffers& scene, uint32_t accel);

// Positions (count, 3 corners, xyz) as v0/v1/v2 records; a non-finite coordinate is refused,
// naming its triangle.
std::vector<ShadowTriangle> shadow_triangles(const float* positions, uint32_t count);

// The ulp origin rule's fallback below `threshold` (|coordinate|): a move of `offset` times n.
struct UlpOrigin {
    float threshold = 0, offset = 0;
};
UlpOrigin ulp_origin(float max_abs);

// A scene checked and laid out on the host, not yet on the device.
struct HostScene {
    std::vector<ShadowTriangle> triangles;
    std::vector<RasterVertex> vertices;   // distinct records
    std::vector<uint32_t> corner_vertex;  // per triangle corner: its record in vertices
    std::vector<TriShading> shading;
    std::vector<Object> objects;
    uint32_t enclosure_triangles = 0;
    float max_abs = 0;  // largest |coordinate|
};

// Checks the arguments of hvk_set_scene (a one-line error naming the fault) and lays them out;
// nothing is allocated on the device, so a refused scene leaves the current one as it was.
HostScene prepare_scene(const Context& ctx, const float* positions, const float* normals, const float* albedo,
                        uint32_t triangle_count, const float* spheres, const uint32_t* ranges, uint32_t object_count,
                        uint32_t enclosure_triangles);
std::unique_ptr<SceneBuffers> upload_scene(const Context& ctx, HostScene&& host);

// Uploads the scene's vertex records for the shadow map's draws, once per scene (a configuration
// without a map never needs them).
void ensure_map_vertices(const Context& ctx, SceneBuffers& scene);

}  // namespace hvk
