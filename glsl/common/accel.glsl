#ifndef HVK_ACCEL_GLSL
#define HVK_ACCEL_GLSL
// The accel mode, chosen once: each ray pass is compiled once per mode with HVK_VARIANT_ACCEL set
// (CMakeLists.txt, hvk_shader_variants), and this includes that mode's file. Every mode's file
// defines the same two functions:
//   bool trace(vec3 o, vec3 d, bool any_hit, bool skip_enclosure, inout float tmax,
//              out uint hit_tri, inout uint tests)
//     true on a hit; tmax shrinks to the hit distance, hit_tri names the triangle (in the
//     mode's triangle order). skip_enclosure: leave out the scene's convex enclosure
//     (frame.counts.y triangles, 0 when the host could not prove the skip exact): a segment whose
//     two ends are strictly inside a convex enclosure cannot cross its faces.
//   bool geometry_misses_cone(LightCone k)
//     true only when no triangle can meet the cone (lit.glsl); false whenever it cannot tell.
// and ACCEL_HAS_BOUNDS: whether it has bounds to test a cone against at all. A mode that can leave
// out the receiver's own object defines HVK_ACCEL_RECEIVER_SKIP (shadow.comp receiver_clear).
#include "hvk_constants.h"
#ifndef HVK_VARIANT_ACCEL
#error "compile with -DHVK_VARIANT_ACCEL=<HVK_ACCEL_* value>"
#endif
// The values of HVK_ACCEL_NONE, _SPHERES, _BVH, _RAYQUERY, _GRID: GLSL's #if takes no 'u' literals.
#if HVK_VARIANT_ACCEL == 0
#include "accel_none.glsl"
#elif HVK_VARIANT_ACCEL == 1
#include "accel_spheres.glsl"
#elif HVK_VARIANT_ACCEL == 2
#include "accel_bvh.glsl"
#elif HVK_VARIANT_ACCEL == 3
#include "accel_rayquery.glsl"
#elif HVK_VARIANT_ACCEL == 4
#include "accel_grid.glsl"
#else
#error "unknown HVK_VARIANT_ACCEL"
#endif
#endif
