#ifndef HVK_SPEC_GLSL
#define HVK_SPEC_GLSL
// Specialization constants of the ray passes (ids in hvk_constants.h; the host sets them per
// configuration, native/pass_shadow.cpp and pass_primary.cpp), so each pipeline compiles only the
// code its configuration runs. The accel mode is not among them: it picks a compiled variant of
// the shader (accel.glsl), so a variant binds only the buffers its traversal reads.
#include "hvk_constants.h"
layout(constant_id = HVK_SPEC_SPP) const uint SPP = 3u;
layout(constant_id = HVK_SPEC_COUNT_TESTS) const bool COUNT_TESTS = false;  // the counting variant
layout(constant_id = HVK_SPEC_SKIP_HORIZON) const bool SKIP_HORIZON = false;  // HVK_SKIP_HORIZON
layout(constant_id = HVK_SPEC_SKIP_LIT) const bool SKIP_LIT = false;  // HVK_SKIP_LIT, see lit.glsl
layout(constant_id = HVK_SPEC_NODE_FETCH) const uint NODE_FETCH = 0u;  // HVK_FETCH_*, see bvh.glsl
layout(constant_id = HVK_SPEC_SAMPLER) const uint SAMPLER = 0u;  // HVK_SAMPLER_*, see samplers.glsl
layout(constant_id = HVK_SPEC_INTERSECT) const uint INTERSECT = 0u;  // HVK_INTERSECT_*, see intersect.glsl
layout(constant_id = HVK_SPEC_ORIGIN) const uint ORIGIN = 0u;  // HVK_ORIGIN_*, see origin.glsl
layout(constant_id = HVK_SPEC_STRATA_X) const uint STRATA_X = 1u;  // SAMPLER_STRATIFIED: strata columns, divides SPP
// Adaptive sampling: cast ADAPTIVE rays first and stop there when they all agree (0: off).
layout(constant_id = HVK_SPEC_ADAPTIVE) const uint ADAPTIVE = 0u;
layout(constant_id = HVK_SPEC_SAMPLE_LANES) const bool SAMPLE_LANES = false;  // see shadow.comp
layout(constant_id = HVK_SPEC_TRI_FETCH) const uint TRI_FETCH = 0u;  // HVK_FETCH_*, see triangles.glsl
layout(constant_id = HVK_SPEC_TRAVERSAL) const uint TRAVERSAL = 0u;  // HVK_TRAVERSAL_*, see bundle.glsl
// Bundle traversal: candidate leaves a bundle lists before it falls back to per-ray walks.
layout(constant_id = HVK_SPEC_BUNDLE_CAPACITY) const uint BUNDLE_CAPACITY = HVK_BUNDLE_CAPACITY;
// Bundle traversal: pixels each invocation shades down its column (a bundle: subgroup x rows).
layout(constant_id = HVK_SPEC_BUNDLE_ROWS) const uint BUNDLE_ROWS = HVK_BUNDLE_ROWS;
layout(constant_id = HVK_SPEC_BUNDLE_BOUND) const uint BUNDLE_BOUND = 0u;  // HVK_BUNDLE_BOUND_*, see bundle.glsl
layout(constant_id = HVK_SPEC_ANY_HIT_WALK) const uint ANY_HIT_WALK = 0u;  // HVK_WALK_*, see bvh.glsl
#endif
