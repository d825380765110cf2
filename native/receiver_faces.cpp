#include "receiver_faces.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "hvk_constants.h"

namespace hvk {
namespace {

using D3 = std::array<double, 3>;

D3 d3(const Vec4& v) { return {v.x, v.y, v.z}; }
double dot(const D3& a, const D3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
float coord(const Vec4& v, int a) { return a == 0 ? v.x : a == 1 ? v.y : v.z; }

// Object numbers k + 1 up to this are exact in float32.
constexpr uint32_t kExactTags = 1u << 24;

// The least distance the ulp rule moves a point of triangle t along the unit vector u, for the
// stored normal n it pushes along (origin.glsl shadow_origin): per axis, int(256 n) ulps of the
// coordinate, or below the threshold the fallback offset times n. An ulp is taken at the least
// |coordinate| the triangle reaches on that axis, halved (a move toward zero may cross into a
// binade of half-size ulps).
double least_push(const ShadowTriangle& t, const D3& n, const D3& u, float threshold, float offset) {
    double push = 0;
    for (int a = 0; a < 3; ++a) {
        const float c0 = coord(t.v0, a), c1 = coord(t.v1, a), c2 = coord(t.v2, a);
        const bool same_sign = (c0 > 0 && c1 > 0 && c2 > 0) || (c0 < 0 && c1 < 0 && c2 < 0);
        const float least = same_sign ? std::min({std::fabs(c0), std::fabs(c1), std::fabs(c2)}) : 0.0f;
        const float at = std::max(least, threshold);
        const double ulp = double(std::nextafter(at, std::numeric_limits<float>::infinity()) - at);
        const double steps = std::fabs(double(int(float(HVK_OFFSET_ULPS) * float(n[a]))));
        double moved = std::fabs(u[a]) * steps * 0.5 * ulp;  // each step along sign(n_a), as u_a is
        if (least < threshold) moved = std::min(moved, double(offset) * n[a] * u[a]);
        push += moved;
    }
    return push;
}

}  // namespace

std::vector<float> receiver_face_tags(const std::vector<ShadowTriangle>& tris, const float* normals,
                                      const uint32_t* ranges, uint32_t object_count, float ulp_threshold,
                                      float ulp_offset) {
    std::vector<float> tags(tris.size(), 0.0f);
    for (uint32_t k = 0; k < object_count && k + 1 <= kExactTags; ++k) {
        const uint32_t first = ranges[2 * k], count = ranges[2 * k + 1];
        if (count > kReceiverFacesMaxTriangles) continue;
        for (uint32_t i = first; i < first + count; ++i) {
            const ShadowTriangle& t = tris[i];
            // Everything along the stored normal, which the origin rule pushes along and the shader
            // measures the light point with: it need not be the triangle's plane's, nor unit.
            const D3 n{normals[3 * i], normals[3 * i + 1], normals[3 * i + 2]};
            const double len = std::sqrt(dot(n, n));
            if (!(len > 0)) continue;
            const D3 u{n[0] / len, n[1] / len, n[2] / len};
            const double margin = least_push(t, n, u, ulp_threshold, ulp_offset) / HVK_RECEIVER_MARGIN_DIVISOR;
            // Where along u the triangle's points lie (a receiver p is one of them), and the object's corners.
            const double t_lo = std::min({dot(u, d3(t.v0)), dot(u, d3(t.v1)), dot(u, d3(t.v2))});
            const double t_hi = std::max({dot(u, d3(t.v0)), dot(u, d3(t.v1)), dot(u, d3(t.v2))});
            double k_lo = HUGE_VAL, k_hi = -HUGE_VAL;
            for (uint32_t j = first; j < first + count; ++j)
                for (const Vec4* v : {&tris[j].v0, &tris[j].v1, &tris[j].v2}) {
                    k_lo = std::min(k_lo, dot(u, d3(*v)));
                    k_hi = std::max(k_hi, dot(u, d3(*v)));
                }
            // The object's corners at most `margin` in front of any receiver's plane along u (tag
            // +), or along -u (tag -). The dot products round at ~1e-16 of the coordinates, far
            // below any margin.
            if (k_hi - t_lo <= margin)
                tags[i] = float(k + 1);
            else if (t_hi - k_lo <= margin)
                tags[i] = -float(k + 1);
        }
    }
    return tags;
}

}  // namespace hvk
