/* Every constant shared by the C ABI, the shaders and Python, defined once. Valid C and GLSL: only
 * #defines of integer literals and comments. Included by hybridvk.h and by the shaders
 * (glsl/common); hybrid_vk/constants.py reads this file (installed beside the library). */
#ifndef HVK_CONSTANTS_H
#define HVK_CONSTANTS_H

/* Bumped whenever a struct of hybridvk.h or a value here changes meaning; checked at load. */
#define HVK_ABI_VERSION 10

/* Status codes of every hvk_* call. */
#define HVK_OK 0
#define HVK_ERROR_VULKAN 1           /* a Vulkan call failed; the message names it */
#define HVK_ERROR_INVALID_ARGUMENT 2 /* bad input from the caller */
#define HVK_ERROR_OUT_OF_MEMORY 3    /* would not fit, or an allocation failed */
#define HVK_ERROR_UNSUPPORTED 4      /* beyond what the device can do */

/* hvk_config.accel: how shadow (and primary) rays find the triangles they may hit. */
#define HVK_ACCEL_NONE 0u     /* every triangle (the thesis's unoptimized run) */
#define HVK_ACCEL_SPHERES 1u  /* each object's bounding sphere first (the thesis's Listing 7) */
#define HVK_ACCEL_BVH 2u      /* our binned-SAH BVH, traversed in the shader */
#define HVK_ACCEL_RAYQUERY 3u /* the driver's acceleration structure, through GL_EXT_ray_query */
#define HVK_ACCEL_GRID 4u     /* a uniform grid of the objects' bounding spheres, walked cell by cell */
#define HVK_ACCEL_COUNT 5u

/* hvk_config.primary: what makes the G-buffer. */
#define HVK_PRIMARY_RASTER 0u
#define HVK_PRIMARY_RAY 1u
#define HVK_PRIMARY_COUNT 2u

/* hvk_config.sampler: where shadow rays end on the light (glsl/common/samplers.glsl). */
#define HVK_SAMPLER_VOLUME 0u     /* uniform in the light's ball (the thesis's rule; biased) */
#define HVK_SAMPLER_SURFACE 1u    /* uniform on the whole sphere (biased) */
#define HVK_SAMPLER_CONE 2u       /* uniform in the cone the light subtends (unbiased) */
#define HVK_SAMPLER_THESIS 3u     /* the thesis's one 1024-point table, the same for every pixel (biased) */
#define HVK_SAMPLER_STRATIFIED 4u /* cone, jittered strata (unbiased) */
#define HVK_SAMPLER_SOBOL 5u      /* cone, Owen-scrambled 2-D Sobol points (unbiased) */
#define HVK_SAMPLER_COUNT 6u
#define HVK_THESIS_TABLE 1024u /* entries of the thesis's shared table */

/* hvk_config.intersect: the ray-triangle test of both ray passes. */
#define HVK_INTERSECT_MT 0u         /* Moller-Trumbore (the thesis's test) */
#define HVK_INTERSECT_WATERTIGHT 1u /* Woop-Benthin-Wald watertight test + conservative box test */
#define HVK_INTERSECT_COUNT 2u

/* hvk_config.origin: where shadow rays start. */
#define HVK_ORIGIN_FIXED 0u /* p + shadow_offset * n */
#define HVK_ORIGIN_ULP 1u   /* p moved by ulps of itself along n (Waechter-Binder), absolute near 0 */
#define HVK_ORIGIN_COUNT 2u
#define HVK_OFFSET_ULPS 256 /* the ulp rule: ulps per unit of normal (Waechter & Binder; glsl/common/origin.glsl) */
/* The receiver skip's proof (native/receiver_faces.hpp, glsl/shadow.comp receiver_clear): an object's
   corners may lie up to 1/HVK_RECEIVER_MARGIN_DIVISOR of the ulp rule's least push in front of its
   receiver's plane, and a light point must lie HVK_RECEIVER_LIGHT_PUSHES pushes in front of p. */
#define HVK_RECEIVER_MARGIN_DIVISOR 4
#define HVK_RECEIVER_LIGHT_PUSHES 2

/* hvk_config.bvh_node_fetch and .triangle_fetch: where the shader reads nodes / triangle corners. */
#define HVK_FETCH_STORAGE 0u /* storage buffer */
#define HVK_FETCH_TEXEL 1u   /* uniform texel buffer (RGBA32F textureBuffer) */
#define HVK_FETCH_COUNT 2u

/* hvk_config.as_order: the order --accel rayquery hands the triangles to the driver's builder in
 * (Mesa 25.0's lavapipe splits them by that order, not by space). */
#define HVK_AS_ORDER_MORTON 0u /* by the Morton code of their centroids */
#define HVK_AS_ORDER_LEAF 1u   /* our BVH's leaf order */
#define HVK_AS_ORDER_INDEX 2u  /* as the scene lists them */
#define HVK_AS_ORDER_COUNT 3u

/* hvk_config.shadows: how the shadow factor is made. The map techniques add a `map` pass (the six
 * faces of a cube shadow map from the light's centre, native/pass_map.cpp) and look it up in the
 * `shadow` pass (glsl/shadow_map.comp) instead of casting rays. */
#define HVK_SHADOWS_RAYS 0u     /* spp rays per pixel to points on the light (the thesis's technique) */
#define HVK_SHADOWS_MAP_HARD 1u /* one comparison per pixel against the map: the light's centre as a point */
#define HVK_SHADOWS_MAP_PCF 2u  /* map_taps comparisons over a Poisson disk of the light's size */
#define HVK_SHADOWS_MAP_PCSS 3u /* blocker search, penumbra width, then PCF (Fernando 2005) */
#define HVK_SHADOWS_COUNT 4u
#define HVK_MAP_MIN_SIZE 256u /* hvk_config.map_size: texels along a cube face's side */
#define HVK_MAP_MAX_SIZE 4096u
#define HVK_MAP_MAX_TAPS 64u /* hvk_config.map_taps: PCF and blocker-search taps (glsl/common/poisson.glsl) */
#define HVK_MAP_FACES 6u     /* cube layers +x, -x, +y, -y, +z, -z: bit k of hvk_scene_stats.map_faces_skipped */

/* hvk_config.traversal: how --accel bvh's shadow rays walk the tree (glsl/common/bundle.glsl). A
 * bundle is a subgroup's pixels: one walk lists the leaves their shaft meets, every ray tests those. */
#define HVK_TRAVERSAL_RAY 0u    /* each ray its own walk */
#define HVK_TRAVERSAL_BUNDLE 1u /* one walk per bundle of coherent rays, its leaves a candidate list */
#define HVK_TRAVERSAL_COUNT 2u
/* hvk_config.bundle_bound: the planes that bound a bundle's shaft besides its box. */
#define HVK_BUNDLE_BOUND_FRUSTUM 0u /* 8 around the axis from the origins to the light, tilted with its taper */
#define HVK_BUNDLE_BOUND_KDOP 1u    /* 8 fixed, the cube's corner directions (a 14-DOP with the box) */
#define HVK_BUNDLE_BOUND_COUNT 2u

/* hvk_config.any_hit_walk: how --accel bvh's any-hit rays walk the tree (glsl/common/bvh.glsl). */
#define HVK_WALK_THREADED 0u /* the threaded entries, skip pointers, no stack (native/bvh_thread.hpp) */
#define HVK_WALK_STACK 1u    /* the nodes with a stack, the nearer child first (as closest-hit rays do) */
#define HVK_WALK_COUNT 2u

/* hvk_config.bvh_sah: what the BVH builder's surface area heuristic weighs a box by, the chance
 * that a ray meets it (native/bvh.cpp). Any tree gives the same any-hit answers; the measure only
 * decides how many boxes a ray visits. */
#define HVK_BVH_SAH_SURFACE 0u /* its surface area: rays of every direction alike (MacDonald & Booth 1990) */
#define HVK_BVH_SAH_LIGHT 1u   /* its solid angle seen from the light: rays that run to the light */
#define HVK_BVH_SAH_COUNT 2u

/* hvk_config.draw_order: the order the raster pass draws the objects after the enclosure in. The
 * depth test keeps the nearest fragment whatever the order, so it decides only how many hidden
 * fragments are shaded: one behind a surface already drawn is rejected before it is shaded
 * (lavapipe tests depth first), one drawn before the surface that hides it is not. */
#define HVK_DRAW_ORDER_SCENE 0u      /* as the scene lists them */
#define HVK_DRAW_ORDER_NEAR_FIRST 1u /* by the nearest point of their bounding spheres to the eye */
#define HVK_DRAW_ORDER_COUNT 2u

/* hvk_config.skips: work skips, each leaving the frame unchanged where its condition holds (the
 * first three and lightbackfaces the shadow factor, backfaces and occluded the G-buffer). */
#define HVK_SKIP_ENCLOSURE 1u       /* shadow rays ignore the scene's convex enclosure (the room) */
#define HVK_SKIP_HORIZON 2u         /* light ball wholly behind the receiver's tangent plane: 1, no rays */
#define HVK_SKIP_LIT 4u             /* "certainly lit": nothing meets the cone from the origin to the light: 0 */
#define HVK_SKIP_BACKFACES 8u       /* the raster pass culls back faces of closed meshes the camera sees from outside */
#define HVK_SKIP_OCCLUDED 16u       /* the raster pass leaves out objects the host proves hidden from the eye */
#define HVK_SKIP_LIGHTBACKFACES 32u /* the shadow BVH or grid drops closed meshes' faces the light is wholly behind */
#define HVK_ALL_SKIPS 63u

/* hvk_config.denoise: a filter of the shadow factor between the shadow pass and the composite
 * (native/pass_denoise.cpp). Each needs the shadow pass's extra outputs (HVK_BINDING_SHADOW_AUX),
 * compiled in only when a denoiser is on. */
#define HVK_DENOISE_NONE 0u   /* the composite reads the shadow pass's own estimate */
#define HVK_DENOISE_AAF 1u    /* AAF-sized separable cross-bilateral (Mehta et al. 2012): nearest blockers */
#define HVK_DENOISE_ATROUS 2u /* variance-guided a-trous wavelet (Schied et al. 2017, spatial part) */
#define HVK_DENOISE_COUNT 3u
#define HVK_AAF_MAX_RADIUS 32   /* taps each side of a pixel, at most (NRD SIGMA's cap) */
#define HVK_AAF_BORROW_RADIUS 5 /* a pixel takes the smallest width within this many pixels (AAF's 11x11) */
#define HVK_ATROUS_LEVELS 5     /* a-trous levels, steps 1, 2, 4, 8, 16 (SVGF's five) */

/* Binding numbers. Each pass has its own set 0 holding only what it reads or writes; a number names
 * the same resource in every pass that binds it (native/binding_table.cpp has the types). */
#define HVK_BINDING_FRAME 0        /* uniform FrameParams */
#define HVK_BINDING_POSITION 1     /* rgba32f image: world position, w = 1 where there is a surface */
#define HVK_BINDING_NORMAL 2       /* rgba32f image: normal facing the viewer */
#define HVK_BINDING_TRIANGLES 3    /* storage: 3 vec4 per triangle (v0, v1, v2) */
#define HVK_BINDING_OBJECTS 4      /* storage: Object per object (--accel spheres) */
#define HVK_BINDING_SHADOW 5       /* r32f image: shadow factor (blocked fraction) */
#define HVK_BINDING_TEST_COUNTS 6  /* storage: uint per pixel, written by the counting shadow pass */
#define HVK_BINDING_TRI_SHADING 7  /* storage: 2 vec4 per triangle (normal, albedo), primary rays */
#define HVK_BINDING_PHONG 8        /* rgba32f image: Phong colour */
#define HVK_BINDING_AMBIENT 9      /* rgba32f image: ambient term alone */
#define HVK_BINDING_FINAL 10       /* rgba8 image: composited frame */
#define HVK_BINDING_BVH_NODES 11   /* storage: BvhNode per interior node (--accel bvh) */
#define HVK_BINDING_BVH_IDS 12     /* storage: uint per triangle, accel structure order -> scene order */
#define HVK_BINDING_BVH_TEXELS 13  /* uniform texel buffer: the same BvhNodes, 4 RGBA32F texels each */
#define HVK_BINDING_TRI_TEXELS 14  /* uniform texel buffer: the triangles, 3 RGBA32F texels each */
#define HVK_BINDING_PROBE 15       /* storage: the loop-cap probe's result (native/context.cpp) */
#define HVK_BINDING_TLAS 16        /* acceleration structure: the scene's top level (--accel rayquery) */
#define HVK_BINDING_SHADOW_MAP 17  /* sampled image: the cube shadow map, D32 distance from the light / far */
#define HVK_BINDING_MAP_COMPARE 18 /* sampler: depth compare (GREATER: 1 = blocked), 2x2 linear where offered */
#define HVK_BINDING_MAP_NEAREST 19 /* sampler: nearest texel, no compare (blocker depths) */
#define HVK_BINDING_SHADOW_AUX 20  /* rgba32f image: blocked count, rays, variance, nearest blocker (denoise on) */
#define HVK_BINDING_DENOISED 21    /* r32f image: the denoised shadow factor the composite reads (denoise on) */
#define HVK_BINDING_DENOISE_A 22   /* rgba32f image: the denoiser's intermediate results */
#define HVK_BINDING_DENOISE_B 23   /* rgba32f image: the same, the other of a ping-pong pair */
#define HVK_BINDING_GRID_TEXELS 24 /* uniform texel buffer: the grid's cells and references (--accel grid) */
#define HVK_BINDING_COUNT 25

/* Specialization constant ids of the ray passes (glsl/common/spec.glsl). */
#define HVK_SPEC_SPP 0
#define HVK_SPEC_COUNT_TESTS 1
#define HVK_SPEC_SKIP_HORIZON 2
#define HVK_SPEC_SKIP_LIT 3
#define HVK_SPEC_NODE_FETCH 4
#define HVK_SPEC_GROUP_X 5
#define HVK_SPEC_GROUP_Y 6
#define HVK_SPEC_SAMPLER 7
#define HVK_SPEC_INTERSECT 8
#define HVK_SPEC_ORIGIN 9
#define HVK_SPEC_STRATA_X 10
#define HVK_SPEC_ADAPTIVE 11
#define HVK_SPEC_SAMPLE_LANES 12
#define HVK_SPEC_TRI_FETCH 13
#define HVK_SPEC_PROBE_ITERATIONS 14
#define HVK_SPEC_MAP_TAPS 15        /* the shadow-map lookup's taps (glsl/shadow_map.comp) */
#define HVK_SPEC_NEAREST_BLOCKER 16 /* shadow pass with outputs for a denoiser: closest hits, not first */
/* The denoise passes' (glsl/denoise_aaf.comp, denoise_atrous.comp). */
#define HVK_SPEC_DENOISE_STAGE 17 /* which of the pass's dispatches this pipeline is */
#define HVK_SPEC_DENOISE_MU 18    /* the filter's strength (float bits): larger is narrower */
#define HVK_SPEC_TRAVERSAL 19
#define HVK_SPEC_BUNDLE_CAPACITY 20
#define HVK_SPEC_BUNDLE_ROWS 21
#define HVK_SPEC_BUNDLE_BOUND 22
#define HVK_SPEC_ANY_HIT_WALK 23

/* The counting shadow pass's word per pixel: the low bits count triangle tests. */
#define HVK_COUNT_TESTS_MASK 0x1fffffffu
#define HVK_COUNT_STOPPED_BIT 0x20000000u   /* adaptive sampling stopped after its first round */
#define HVK_COUNT_ANSWERED_BIT 0x40000000u  /* a skip answered the pixel without rays */
#define HVK_COUNT_TRUNCATED_BIT 0x80000000u /* the driver cut one of the pixel's loops short */
/* It writes HVK_COUNT_WORDS words per pixel, each word k in a plane of its own (index k * pixels +
 * pixel): 0 the word above; 1 the pixel's bundle (bundle traversal; 0 otherwise); 2 the ray-box
 * slab tests of the pixel's rays; 3 the box-shaft tests of the walk the pixel leads; 4 that walk's
 * record (0: it leads none; one pixel of each bundle leads its walk); 5 the slab tests of the
 * pixel's rays' own walks (per-ray traversal, or an overflowed bundle's); 6 the lane-slots the
 * subgroup spent on walks whose count one of the pixel's invocations took (glsl/shadow.comp
 * count_walk). */
#define HVK_COUNT_WORDS 7u
#define HVK_COUNT_BUNDLE_MEMBER_BIT 0x20000000u   /* the pixel cast its rays in a bundle */
#define HVK_COUNT_BUNDLE_FALLBACK_BIT 0x40000000u /* ... and they walked the tree each: its walk overflowed */
#define HVK_COUNT_WALK_BIT 0x80000000u            /* a walk's record: the pixel leads this walk */
#define HVK_COUNT_WALK_OVERFLOW_BIT 0x40000000u   /* its leaves overflowed the capacity */
#define HVK_COUNT_WALK_CANDIDATES_MASK 0xffffu    /* candidate leaves it listed */
/* Walks by candidate leaves listed (hvk_shadow_counts): bin 0 none, bin k in [2^(k-1), 2^k). */
#define HVK_BUNDLE_HISTOGRAM_BINS 12

#define HVK_LOCAL_SIZE 8             /* compute passes run 8 x 8 invocations per workgroup */
#define HVK_TILE_RUN 8u              /* strided tile order (glsl/common/tiles.glsl): tiles a run */
#define HVK_TILE_STRIP_RUNS 8u       /* ... and runs a strip (fewer on a small image) */
#define HVK_LANE_SLOTS 1024          /* shared-memory slots of the shadow pass with sample lanes */
#define HVK_BVH_STACK 64             /* the traversal's stack; the builder never makes a deeper tree */
#define HVK_BVH_LEAF_BIT 0x80000000u /* marks a BVH child reference as a leaf */
#define HVK_MAX_SPP 65536
/* Bundle traversal's defaults, measured (results/bundle-capacity.csv, bundle-rows.csv): 64 leaves
 * (16-256 within 10 %, 64 fastest at step 5), 8 rows, an 8 x 8 tile on 8-lane subgroups (1.4x faster
 * than a row of 8 at step 5, 1.25x at step 10). */
#define HVK_BUNDLE_CAPACITY 64u       /* candidate leaves a bundle holds before it falls back (default) */
#define HVK_BUNDLE_MAX_CAPACITY 1024u /* the most hvk_config.bundle_capacity may ask for */
#define HVK_BUNDLE_ROWS 8u            /* pixels a lane shades down its column: a bundle is subgroup x rows (default) */
#define HVK_BUNDLE_MAX_ROWS 32u       /* the most hvk_config.bundle_rows may ask for (a bit mask of them) */
/* With many rays a pixel a bundle of half the rows (8 x 4 pixels) pays: its shaft is tighter and its
 * walk still serves 8 x 4 x spp rays. Measured at spp 4, 8 and 16, both orders, two views and two
 * resolutions (results/bundle-rows-spp*.csv): 0.91-0.97x the 8-row pass at steps 5 and 7 from spp 8,
 * 0.97-1.03x at step 10; at spp 4 1.00x, 0.97x, 1.06x. */
#define HVK_BUNDLE_MANY_SPP 8u      /* from this spp on ... */
#define HVK_BUNDLE_ROWS_MANY_SPP 4u /* ... the default rows are these */

/* The frame: at most this many passes, each reported by name (hvk_frame_passes). */
#define HVK_MAX_PASSES 8
#define HVK_PASS_NAME_BYTES 32

#endif
