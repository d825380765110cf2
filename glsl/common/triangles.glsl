#ifndef HVK_TRIANGLES_GLSL
#define HVK_TRIANGLES_GLSL
// The scene's triangles as the ray tests read them, 48 bytes each (native/layouts.hpp
// ShadowTriangle). With --accel bvh the same bindings hold them in BVH leaf order (the
// enclosure's triangles first, in place).
//   [0] v0.xyz, w unused   [1] v1.xyz   [2] v2.xyz
// The corners themselves, not v0 + edges: the watertight test needs every shared corner to be
// the same float in each triangle around it, and v0 + (v1 - v0) is not v1 in float32.
#include "spec.glsl"
layout(set = 0, binding = HVK_BINDING_TRIANGLES, std430) readonly buffer Triangles { vec4 tri[]; };
layout(set = 0, binding = HVK_BINDING_TRI_TEXELS) uniform textureBuffer tri_texels;  // the same, 3 RGBA32F texels each

// TRI_FETCH: where corners are read (storage measured faster: native/layouts.hpp ShadowTriangle).
vec3 tri_corner(uint k) { return TRI_FETCH == HVK_FETCH_TEXEL ? texelFetch(tri_texels, int(k)).xyz : tri[k].xyz; }
#endif
