#include "receiver_faces.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "hvk_constants.h"

namespace hvk {
namespace {

using D3 = std::array<double, 3>;

D3 sub(const Vec4& a, const Vec4& b) { return {double(a.x) - b.x, double(a.y) - b.y, double(a.z) - b.z}; }
double dot(const D3& a, const D3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
D3 cross(const D3& a, const D3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
float coord(const Vec4& v, int a) { return a == 0 ? v.x : a == 1 ? v.y : v.z; }

// The vertex record's normal must be the plane's (the origin rule pushes along it, origin.glsl).
constexpr double kNormalCos = 0.999;
// Largest object number k + 1 that float32 holds exactly.
constexpr uint32_t kExactTags = 1u << 24;
// The share of the least push an object's corner may lie in front of the plane. The push clears
// the G-buffer position's own distance from the plane 5.5 times over (origin.glsl), so the origin
// lies at least 0.8 of it in front, and shadow.comp asks the light point for twice the push.
constexpr double kPushShare = 0.25;

// The least distance the ulp rule moves a point of triangle t along the unit normal n
// (origin.glsl shadow_origin): per axis, int(256 n) ulps of the coordinate, or below the
// threshold the fallback offset times n. An ulp is taken at the least |coordinate| the triangle
// reaches on that axis, halved (a move toward zero may cross into a binade of half-size ulps).
double least_push(const ShadowTriangle& t, const D3& n, float threshold, float offset) {
    double push = 0;
    for (int a = 0; a < 3; ++a) {
        const float c0 = coord(t.v0, a), c1 = coord(t.v1, a), c2 = coord(t.v2, a);
        const bool same_sign = (c0 > 0 && c1 > 0 && c2 > 0) || (c0 < 0 && c1 < 0 && c2 < 0);
        const float least = same_sign ? std::min({std::fabs(c0), std::fabs(c1), std::fabs(c2)}) : 0.0f;
        const float at = std::max(least, threshold);
        const double ulp = double(std::nextafter(at, std::numeric_limits<float>::infinity()) - at);
        const double steps = std::fabs(double(int(float(HVK_OFFSET_ULPS) * float(n[a]))));
        double moved = std::fabs(n[a]) * steps * 0.5 * ulp;
        if (least < threshold) moved = std::min(moved, double(offset) * n[a] * n[a]);
        push += moved;
    }
    return push;
}

}  // namespace

std::vector<float> receiver_face_tags(const std::vector<ShadowTriangle>& tris, const float* normals,
                                      const uint32_t* ranges, uint32_t object_count, float ulp_threshold,
                                      float ulp_offset) {
    std::vector<float> tags(tris.size(), 0.0f);
    for (uint32_t k = 0; k < object_count && k + 1 < kExactTags; ++k) {
        const uint32_t first = ranges[2 * k], count = ranges[2 * k + 1];
        if (count > kReceiverFacesMaxTriangles) continue;
        for (uint32_t i = first; i < first + count; ++i) {
            const ShadowTriangle& t = tris[i];
            const D3 plane = cross(sub(t.v1, t.v0), sub(t.v2, t.v0));
            const D3 record{normals[3 * i], normals[3 * i + 1], normals[3 * i + 2]};
            const double len = std::sqrt(dot(plane, plane)), len_record = std::sqrt(dot(record, record));
            if (!(len > 0 && len_record > 0)) continue;
            const double cos = dot(plane, record) / (len * len_record);
            if (std::fabs(cos) < kNormalCos) continue;
            const D3 unit{record[0] / len_record, record[1] / len_record, record[2] / len_record};
            const double margin = kPushShare * least_push(t, unit, ulp_threshold, ulp_offset);
            // The object's corners' signed distances from the plane, as the record's normal faces.
            double front = 0, back = 0;
            for (uint32_t j = first; j < first + count; ++j)
                for (const Vec4* v : {&tris[j].v0, &tris[j].v1, &tris[j].v2}) {
                    const double side = dot(plane, sub(*v, t.v0)) / len * (cos > 0 ? 1.0 : -1.0);
                    front = std::max(front, side);
                    back = std::max(back, -side);
                }
            if (front <= margin)
                tags[i] = float(k + 1);
            else if (back <= margin)
                tags[i] = -float(k + 1);
        }
    }
    return tags;
}

}  // namespace hvk
