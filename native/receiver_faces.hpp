// The receiver skip's proof (--accel grid): a shadow ray may leave out the object its receiver
// lies on where the receiver's triangle is a supporting plane of that object, seen from its free
// side. Every corner of the object lies on or behind that plane (within a margin the ray clears),
// so every triangle of it does, and a segment lying wholly in front of the plane by more than the
// margin cannot meet any. The shadow pass checks the segment's part per ray (shadow.comp
// receiver_clear).
#pragma once
#include <cstdint>
#include <vector>

#include "layouts.hpp"

namespace hvk {

// Objects of more triangles than this are not examined (the proof costs count^2 per object): their
// faces get tag 0, and their rays test them as before.
constexpr uint32_t kReceiverFacesMaxTriangles = 64;

// Per triangle, the tag the raster pass carries to the G-buffer (raster.vert, raster.frag,
// shading.glsl receiver_object; primary.comp names no object): +(k+1) when every corner of object k
// lies behind the plane through each point of the triangle with the triangle's stored normal u
// (its vertex record's, which the origin rule pushes along), -(k+1) when in front of it, else 0;
// 0 too for an object too large to examine and where k+1 is not exact in float32. "Behind" allows
// a corner 1/HVK_RECEIVER_MARGIN_DIVISOR of the least push the ulp origin rule gives any point of
// the triangle along u in front (a face's two triangles are coplanar only to the rounding of their
// float32 corners). ulp_threshold, ulp_offset: the rule's fallback below that |coordinate|
// (scene.hpp UlpOrigin).
std::vector<float> receiver_face_tags(const std::vector<ShadowTriangle>& tris, const float* normals,
                                      const uint32_t* ranges, uint32_t object_count, float ulp_threshold,
                                      float ulp_offset);

}  // namespace hvk
