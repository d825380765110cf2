/* hybridvk native host: a plain C ABI over a headless Vulkan renderer.
 * Every function returns an HVK_* status; on failure hvk_last_error() holds one line naming the
 * failing call. Images are row-major with row 0 at the top. */
#ifndef HYBRIDVK_H
#define HYBRIDVK_H
#include <stddef.h>
#include <stdint.h>

#if defined(HVK_BUILD)
#define HVK_API __attribute__((visibility("default")))
#else
#define HVK_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

#include "hvk_constants.h" /* status codes, modes, bindings: every shared constant */

typedef struct hvk_context hvk_context;

typedef struct hvk_device_info {
    char device_name[256];
    char driver_name[256];
    char driver_info[256];
    uint32_t api_version;
    uint32_t driver_version;
    uint32_t vendor_id;
    uint32_t device_id;
    uint32_t device_type; /* VkPhysicalDeviceType */
    uint32_t max_image_dimension_2d;
    uint32_t max_storage_buffer_range;
    uint32_t max_compute_work_group_invocations;
    uint32_t subgroup_size;
    uint32_t timestamp_valid_bits;
    float timestamp_period_ns;
    uint32_t max_texel_buffer_elements;
    uint32_t loop_iteration_cap;  /* loops of one invocation together stop at this (probed); 0 = none */
    uint32_t shader_float64;      /* listed: supported; of a context: enabled, and then the watertight
                                     test settles edge-function ties in double */
    uint32_t ray_query;           /* VK_KHR_ray_query and VK_KHR_acceleration_structure: listed, or enabled */
    uint32_t subgroup_operations; /* VkSubgroupFeatureFlags of the compute stage (0 if it has none) */
    uint64_t max_memory_allocation_size;
    uint64_t device_local_heap_bytes;
    uint32_t max_image_dimension_cube; /* the largest shadow-map face */
    uint32_t depth_compare_linear;     /* D32 depth filters linearly: 2x2 compare filtering per PCF tap */
} hvk_device_info;

typedef struct hvk_config {
    uint32_t width, height;
    uint32_t spp;     /* shadow rays per pixel */
    uint32_t accel;   /* HVK_ACCEL_* */
    uint32_t primary; /* HVK_PRIMARY_* */
    uint32_t seed;
    uint32_t skips;          /* HVK_SKIP_* bits */
    uint32_t bvh_node_fetch; /* HVK_FETCH_*: where --accel bvh reads its nodes from */
    uint32_t shadow_group_x; /* shadow-pass workgroup shape; 0 x 0 means the default 8 x 8 */
    uint32_t shadow_group_y;
    uint32_t sampler;         /* HVK_SAMPLER_*: where shadow rays end on the light */
    uint32_t intersect;       /* HVK_INTERSECT_*: ray-triangle test of both ray passes */
    uint32_t origin;          /* HVK_ORIGIN_*: where shadow rays start */
    uint32_t adaptive;        /* 0: off; else cast this many rays first and stop when they agree (< spp) */
    uint32_t sample_lanes;    /* 1: a pixel's spp rays in neighbouring lanes, one each (not with adaptive) */
    uint32_t triangle_fetch;  /* HVK_FETCH_*: where ray tests read triangle corners from */
    uint32_t as_order;        /* HVK_AS_ORDER_*: triangle order for the driver's builder (--accel rayquery) */
    uint32_t shadows;         /* HVK_SHADOWS_*: rays, or a cube shadow map and its lookup */
    uint32_t map_size;        /* texels along a cube face: HVK_MAP_MIN_SIZE..HVK_MAP_MAX_SIZE (or 0 with rays) */
    uint32_t map_taps;        /* PCF and blocker-search taps: 1..HVK_MAP_MAX_TAPS (or 0 with rays) */
    uint32_t denoise;         /* HVK_DENOISE_*: the filter between shadow pass and composite */
    uint32_t traversal;       /* HVK_TRAVERSAL_*: --accel bvh's shadow rays, one walk each or one per bundle */
    uint32_t bundle_capacity; /* bundle traversal: candidate leaves before a bundle falls back; 0: default */
    uint32_t bundle_rows;     /* bundle traversal: pixels each invocation shades down its column; 0: default */
    uint32_t bundle_bound;    /* HVK_BUNDLE_BOUND_*: the planes of a bundle's shaft */
    uint32_t any_hit_walk;    /* HVK_WALK_*: how --accel bvh's any-hit rays walk the tree */
    uint32_t bvh_sah;         /* HVK_BVH_SAH_*: what the BVH builder's SAH weighs a box by */
    uint32_t draw_order;      /* HVK_DRAW_ORDER_*: the order the raster pass draws the objects in */
    float eye[3], target[3], up[3];
    float fov_y_deg, z_near, z_far;
    float light_center[3], light_radius;
    float shadow_offset; /* world units along the normal */
    float map_bias;      /* shadow-map lookups start this many texel footprints along the normal */
    float ambient, diffuse, specular, shininess;
    float denoise_mu; /* the denoiser's strength (> 0, finite): larger is narrower, less bias, more noise */
} hvk_config;

typedef struct hvk_scene_stats {
    double bvh_build_ms; /* 0 until a BVH configuration is made */
    double as_build_ms;  /* the driver's acceleration structures (--accel rayquery), 0 until one is made */
    uint64_t as_bytes;   /* their device memory (bottom and top level) */
    uint32_t bvh_nodes;
    uint32_t bvh_leaves;
    uint32_t bvh_depth;
    uint32_t enclosure_triangles; /* declared by hvk_set_scene */
    uint64_t bvh_bytes;
    uint64_t device_bytes;           /* device memory allocated now */
    uint64_t device_peak_bytes;      /* most ever allocated at once by this context */
    uint32_t enclosure_skip_applied; /* the current configuration skips the enclosure (proven exact) */
    uint32_t bvh_reused; /* the BVH came from the renderer's cache (same triangles as a recent scene): not rebuilt */
    /* The configured frame's shadow map (0 with rays): bit k set, cube face k (+x, -x, +y, -y, +z, -z)
     * has no geometry in its frustum and is not rendered; triangles drawn per frame over all faces;
     * whether PCF taps use the device's 2x2 compare filtering (else one comparison per tap). */
    uint32_t map_faces_skipped;
    uint32_t map_triangles;
    uint32_t map_compare_linear;
    uint32_t backface_skip_applied;       /* the raster pass culls back faces (HVK_SKIP_BACKFACES, proven exact) */
    uint32_t occluded_objects;            /* objects the raster pass leaves out as hidden (HVK_SKIP_OCCLUDED) */
    uint32_t occluded_skip_applied;       /* the raster pass runs the occlusion skip (never with primary rays) */
    uint32_t light_backface_skip_applied; /* the shadow BVH or grid leaves out the light's back faces (proven exact) */
    uint32_t bvh_light_backfaces;         /* the faces it leaves out (HVK_SKIP_LIGHTBACKFACES) */
    /* The grid (--accel grid), 0 until a grid configuration is made: its build, cells, object
     * references over all cells, device memory, and the faces the light-backface skip leaves out. */
    double grid_build_ms;
    uint32_t grid_cells;
    uint32_t grid_references;
    uint64_t grid_bytes;
    uint32_t grid_light_backfaces;
} hvk_scene_stats;

/* A BVH as built for the device, for inspection: nodes (node_count * 16 floats, the layout of
 * glsl/common/bvh.glsl; node_capacity nodes room) and order (triangle_count entries: leaf
 * position -> input triangle; an exact duplicate of a lower-numbered triangle is left out, since it
 * cannot change any hit). Call with nodes = order = NULL first to learn node_count and
 * triangle_count. positions: count * 9 floats. */
typedef struct hvk_bvh_info {
    uint32_t node_count;
    uint32_t leaf_count;
    uint32_t depth;
    uint32_t max_depth;
    uint32_t triangle_count; /* distinct triangles, referenced once each by the leaves */
    double build_ms;
} hvk_bvh_info;

/* One frame's times. pass_ms[i] is the i-th pass of the configured frame, in the order of
 * hvk_frame_passes (timestamps around it); the rest of the array is 0. */
typedef struct hvk_frame_timing {
    double pass_ms[HVK_MAX_PASSES];
    double gpu_ms;  /* first to last timestamp */
    double wall_ms; /* host: submit -> fence */
} hvk_frame_timing;

/* The counting shadow pass's totals (hvk_count_shadow). */
typedef struct hvk_shadow_counts {
    uint64_t triangle_tests;
    uint64_t shadow_rays;      /* pixel samples with a surface (effective rays) */
    uint64_t rays_cast;        /* of those, the ones no skip or adaptive stop answered */
    uint64_t truncated_pixels; /* pixels whose loops the driver cut short: their factor is wrong */
    uint64_t box_tests;        /* the rays' bounding-volume tests: BVH slab tests (a walk tests two boxes
                                  a node; a bundle's ray one a listed leaf), or object spheres */
    uint64_t walks;            /* bundle traversal: walks of the tree for a bundle's shaft (one a bundle with rays) */
    uint64_t overflowed_walks; /* of those, the ones whose leaves overflowed the capacity */
    uint64_t bundle_pixels;    /* pixels that cast rays in a bundle */
    uint64_t fallback_pixels;  /* of those, the ones whose rays walked the tree each (their walk overflowed) */
    uint64_t shaft_box_tests;  /* box-shaft tests of the walks */
    uint64_t candidates;       /* candidate leaves listed, summed over the walks that did not overflow */
    uint64_t candidate_histogram[HVK_BUNDLE_HISTOGRAM_BINS]; /* those walks by leaves listed: bin 0 none,
                                                                bin k [2^(k-1), 2^k) */
    uint64_t walk_box_tests; /* of box_tests, those of per-ray walks (traversal ray, an overflowed bundle's rays) */
    uint64_t walk_slots;     /* lane-slots those walks took: per walk a subgroup ran, its size times its
                                most slab tests in a lane; walk_box_tests / walk_slots is their SIMD use */
} hvk_shadow_counts;

/* Sizes of this header's structs as the library was built, for a caller to check its mirrors. */
typedef struct hvk_abi {
    uint32_t version; /* HVK_ABI_VERSION */
    uint32_t device_info_bytes, config_bytes, scene_stats_bytes, bvh_info_bytes, frame_timing_bytes;
    uint32_t shadow_counts_bytes;
} hvk_abi;

HVK_API const char* hvk_last_error(void);
HVK_API void hvk_abi_get(hvk_abi* out);

/* Devices as the loader lists them; index i is what hvk_create takes. */
HVK_API int hvk_list_devices(hvk_device_info* out, uint32_t capacity, uint32_t* count);
/* device_index < 0: the first GPU, else the first device listed. validation: 0 off, 1 Khronos layer,
 * 2 layer plus synchronization validation. */
HVK_API int hvk_create(int32_t device_index, int32_t validation, hvk_context** out);
HVK_API void hvk_destroy(hvk_context* ctx);
HVK_API int hvk_device_info_get(hvk_context* ctx, hvk_device_info* out);
/* Messages the validation layer has reported so far; the first one is copied to first (if any). */
HVK_API uint32_t hvk_validation_messages(hvk_context* ctx, char* first, size_t capacity);

/* Scene, as flat arrays: positions (M,3,3) f32 corners, normals (M,3), albedo (M,3);
 * objects: spheres (K,4) centre+radius, ranges (K,2) first triangle + count, contiguous and
 * covering 0..M. enclosure_triangles: the first so many triangles (object 0, exactly) form a
 * convex enclosure (the room) that the camera and light are inside, or 0. Any configuration is
 * dropped; call hvk_configure again. */
HVK_API int hvk_set_scene(hvk_context* ctx, const float* positions, const float* normals, const float* albedo,
                          uint32_t triangle_count, const float* spheres, const uint32_t* ranges, uint32_t object_count,
                          uint32_t enclosure_triangles, double* upload_ms);
HVK_API int hvk_scene_stats_get(hvk_context* ctx, hvk_scene_stats* out);
/* Builds the BVH a configuration with bvh_sah = sah (HVK_BVH_SAH_*) builds over the triangles;
 * with HVK_BVH_SAH_LIGHT, light[0..4) is the light ball's centre and radius (else unread). */
HVK_API int hvk_bvh_build(const float* positions, uint32_t count, uint32_t sah, const float* light, float* nodes,
                          uint32_t node_capacity, uint32_t* order, hvk_bvh_info* info);
/* Threads built nodes (node_count, 4, 4) for the light at light[0..3) as a configuration does (the
 * any-hit walk's order): entry_count gets the number of entries; when entries is not NULL, the
 * entries (entry_count, 2, 4) go to entries[0 .. capacity) and the nodes are rewritten in place
 * with each interior child's max.w its entry's texel. */
HVK_API int hvk_bvh_thread(float* nodes, uint32_t node_count, const float* light, float* entries, uint32_t capacity,
                           uint32_t* entry_count);
/* The checks hvk_configure makes before it allocates anything (input ranges, the device's limits,
 * the loop cap, image sizes), for the current scene: HVK_OK when it would be accepted. */
HVK_API int hvk_check_config(hvk_context* ctx, const hvk_config* cfg);
/* Builds images, pipelines and the per-frame command buffer; reports pipeline creation time. */
HVK_API int hvk_configure(hvk_context* ctx, const hvk_config* cfg, double* pipeline_ms);
/* The configured frame's passes, in order: names (each HVK_PASS_NAME_BYTES, NUL-terminated) into
 * names[0 .. capacity), their number into count. */
HVK_API int hvk_frame_passes(hvk_context* ctx, char* names, uint32_t capacity, uint32_t* count);
/* Submits the recorded frame `frames` times, one timing record per frame. */
HVK_API int hvk_render(hvk_context* ctx, uint32_t frames, hvk_frame_timing* timings);
/* Runs the shadow pass once more in a counting variant: exact ray-triangle tests; shadow_rays,
 * the pixel samples with a surface (effective rays); rays_cast, those not answered by a skip; and
 * pixels whose loops the driver cut short (lavapipe's loop cap; their shadow factor is wrong).
 * A shadow-map frame casts no rays: every count is 0. */
HVK_API int hvk_count_tests(hvk_context* ctx, uint64_t* triangle_tests, uint64_t* shadow_rays, uint64_t* rays_cast,
                            uint64_t* truncated_pixels);
/* The same counting pass, all its totals: the four above, bounding-volume tests, and for bundle
 * traversal the bundles, their fallbacks and the histogram of their candidate lists. */
HVK_API int hvk_count_shadow(hvk_context* ctx, hvk_shadow_counts* out);

/* Read back the last frame. shadow: H*W f32. position, normal, phong, ambient: H*W*4 f32. rgba: H*W*4 u8.
 * The composite is rgba = clamp((1 - shadow) * phong + shadow * ambient) (glsl/composite.comp).
 * hvk_read_shadow: the factor the composite used (denoised when a denoiser is on);
 * hvk_read_raw_shadow: the shadow pass's own estimate (the same image when none is);
 * hvk_read_shadow_aux: H*W*4 f32, with a denoiser on only: per pixel the blocked count, the rays
 * cast, the variance estimate of the factor and the nearest blocker's distance (world units; -1:
 * none seen, or not asked for: HVK_DENOISE_ATROUS traces first hits). */
HVK_API int hvk_read_shadow(hvk_context* ctx, float* shadow);
HVK_API int hvk_read_raw_shadow(hvk_context* ctx, float* shadow);
HVK_API int hvk_read_shadow_aux(hvk_context* ctx, float* aux);
HVK_API int hvk_read_gbuffer(hvk_context* ctx, float* position, float* normal);
HVK_API int hvk_read_shading(hvk_context* ctx, float* phong, float* ambient);
HVK_API int hvk_read_final(hvk_context* ctx, uint8_t* rgba);

#ifdef __cplusplus
}
#endif
#endif
