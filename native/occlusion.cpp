#include "occlusion.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "backfaces.hpp"
#include "scene.hpp"

namespace hvk {

namespace {
// A corner in window coordinates (x, y in pixels, z the depth the device writes), or not usable
// where the device could clip the triangle in depth (near or far plane) or far outside the frame
// (where it may clip it to its guard band, and the depth slope's rounding is not bounded below).
struct WindowCorner {
    double x, y, z;
    bool usable;
};

// Depth margins far above the device's rounding: D32 steps are 2^-24 near 1, and the corners'
// depths come from float32 clip coordinates (a few ulps of w over w).
constexpr double kDepthSlack = 1e-6;
// The rasterizer evaluates each fragment's depth from the triangle's plane; its rounding grows
// with the plane's slope times the distance from where the plane is anchored: at most
// kFrameReach frames, since corners farther outside the frame make a triangle unusable.
constexpr double kSlopeSlack = 5e-7;
constexpr double kFrameReach = 3.0;
// A corner this close to the near or far plane in depth may be clipped: such triangles neither
// hide nor are hidden.
constexpr double kClipMargin = 1e-4;
// How near a triangle a pixel centre must lie to count as possibly covered by it, and how far
// from a covered region's boundary to count as surely covered (pixels): far above the
// rasterizer's snapping of corners to 1/256 pixel.
constexpr double kCoverMargin = 1.0 / 16.0;

WindowCorner to_window(const Vec4& p, const std::array<float, 16>& m, uint32_t width, uint32_t height) {
    double clip[4];
    for (int row = 0; row < 4; ++row)  // column-major, as GLSL's mat4 (camera.cpp)
        clip[row] = double(m[row]) * p.x + double(m[4 + row]) * p.y + double(m[8 + row]) * p.z + double(m[12 + row]);
    const double w = clip[3];
    if (!(w > 0.0)) return {0, 0, 0, false};
    // Vulkan's viewport: x and y from [-1, 1] to [0, width] and [0, height], depth as is.
    const double x = (clip[0] / w + 1.0) * 0.5 * width, y = (clip[1] / w + 1.0) * 0.5 * height, z = clip[2] / w;
    const double reach = (kFrameReach - 1.0) / 2.0;  // frames beyond each side
    return {x, y, z,
            z > kClipMargin && z < 1.0 - kClipMargin && std::fabs(x / width - 0.5) <= 0.5 + reach &&
                std::fabs(y / height - 0.5) <= 0.5 + reach};
}

constexpr double kLeastArea2 = 1e-9;  // twice the projected area (pixels²) below which a triangle has no plane

// A triangle in window coordinates: its three edges as distance functions (ex x + ey y + e0: how
// far inside that edge, in pixels) and its depth plane. Of no use where its projected area is
// about 0 (depth_slack: infinite).
struct WindowTriangle {
    double area2;         // twice the signed projected area
    double cx[3], cy[3];  // corners
    double ex[3], ey[3], e0[3];
    double z0, dzdx, dzdy, x0, y0;  // depth z0 + dzdx (x - x0) + dzdy (y - y0)
    double lo_x, hi_x, lo_y, hi_y;  // corners' bounds
};
WindowTriangle window_triangle(const WindowCorner& a, const WindowCorner& b, const WindowCorner& c) {
    WindowTriangle t{};
    const double area2 = (b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y);
    t.area2 = area2;
    if (!(std::fabs(area2) > kLeastArea2)) return t;  // no plane to speak of: depth_slack says so
    const double s = area2 > 0.0 ? 1.0 : -1.0;
    const WindowCorner* v[3] = {&a, &b, &c};
    for (int i = 0; i < 3; ++i) {
        const WindowCorner& p = *v[i];
        const WindowCorner& q = *v[(i + 1) % 3];
        const double len = std::hypot(q.x - p.x, q.y - p.y);
        t.cx[i] = p.x;
        t.cy[i] = p.y;
        t.ex[i] = s * (p.y - q.y) / len;
        t.ey[i] = s * (q.x - p.x) / len;
        t.e0[i] = -(t.ex[i] * p.x + t.ey[i] * p.y);
    }
    t.z0 = a.z;
    t.x0 = a.x;
    t.y0 = a.y;
    t.dzdx = ((b.z - a.z) * (c.y - a.y) - (c.z - a.z) * (b.y - a.y)) / area2;
    t.dzdy = ((c.z - a.z) * (b.x - a.x) - (b.z - a.z) * (c.x - a.x)) / area2;
    t.lo_x = std::min({a.x, b.x, c.x});
    t.hi_x = std::max({a.x, b.x, c.x});
    t.lo_y = std::min({a.y, b.y, c.y});
    t.hi_y = std::max({a.y, b.y, c.y});
    return t;
}

// How far the device's depth of a fragment of the triangle can stray from its plane through the
// corners: infinite for a triangle of no projected area (its plane's slope is unbounded).
double depth_slack(const WindowTriangle& t, uint32_t width, uint32_t height) {
    if (!(std::fabs(t.area2) > kLeastArea2)) return std::numeric_limits<double>::infinity();
    return kDepthSlack + kSlopeSlack * (1.0 + kFrameReach * (std::fabs(t.dzdx) * width + std::fabs(t.dzdy) * height));
}

// How far (px, py) lies inside edge e's line (pixels; negative outside).
double edge_distance(const WindowTriangle& t, int e, double px, double py) {
    return t.ex[e] * px + t.ey[e] * py + t.e0[e];
}

// Distance from (px, py) to the segment from (ax, ay) to (bx, by) (window pixels).
double segment_distance(double px, double py, double ax, double ay, double bx, double by) {
    const double dx = bx - ax, dy = by - ay, len2 = dx * dx + dy * dy;
    const double u = len2 > 0.0 ? std::clamp(((px - ax) * dx + (py - ay) * dy) / len2, 0.0, 1.0) : 0.0;
    return std::hypot(px - ax - u * dx, py - ay - u * dy);
}

// Does (px, py) lie within kCoverMargin of each of the triangle's edge lines? A superset of the
// points within kCoverMargin of it, and so of what the device covers of it.
bool near_triangle(const WindowTriangle& t, double px, double py) {
    for (int e = 0; e < 3; ++e)
        if (edge_distance(t, e, px, py) < -kCoverMargin) return false;
    return true;
}
// Does (px, py) lie inside the triangle or within kCoverMargin of it (Euclidean)?
bool within_margin(const WindowTriangle& t, double px, double py) {
    double least = 0.0;  // the most negative edge distance: inside where it is 0
    for (int e = 0; e < 3; ++e) least = std::min(least, edge_distance(t, e, px, py));
    if (least < -kCoverMargin) return false;  // beyond an edge's line by more: farther from the triangle
    if (least == 0.0) return true;
    for (int e = 0; e < 3; ++e)
        if (segment_distance(px, py, t.cx[e], t.cy[e], t.cx[(e + 1) % 3], t.cy[(e + 1) % 3]) <= kCoverMargin)
            return true;
    return false;
}
double depth_at(const WindowTriangle& t, double px, double py) {
    return t.z0 + t.dzdx * (px - t.x0) + t.dzdy * (py - t.y0);
}

// Pixel centres (x + 0.5, y + 0.5) with x in [x0, x1], y in [y0, y1], within the frame, whose
// centres lie in [lo, hi] widened by `margin`.
struct PixelRect {
    int x0, x1, y0, y1;
    bool empty() const { return x0 > x1 || y0 > y1; }
};
PixelRect pixel_rect(double lo_x, double hi_x, double lo_y, double hi_y, double margin, uint32_t width,
                     uint32_t height) {
    return {int(std::max(0.0, std::ceil(lo_x - margin - 0.5))),
            int(std::min(double(width) - 1.0, std::floor(hi_x + margin - 0.5))),
            int(std::max(0.0, std::ceil(lo_y - margin - 0.5))),
            int(std::min(double(height) - 1.0, std::floor(hi_y + margin - 0.5)))};
}

using PositionKey = std::array<uint32_t, 3>;  // a corner's position, bit for bit
PositionKey position_key(const Vec4& p) {
    PositionKey k{};
    std::memcpy(k.data(), &p, sizeof(k));
    return k;
}
}  // namespace

std::vector<uint8_t> occluded_objects(const SceneBuffers& scene, const hvk_config& cfg,
                                      const std::array<float, 16>& view_proj, const std::vector<Facing>& facing) {
    const uint32_t width = cfg.width, height = cfg.height;
    const std::vector<Object>& objects = scene.host_objects;
    const std::vector<uint32_t>& corners = scene.host_corner_vertex;
    std::vector<WindowCorner> window(scene.host_vertices.size());
    for (size_t i = 0; i < window.size(); ++i)
        window[i] = to_window(scene.host_vertices[i].position, view_proj, width, height);

    // Per pixel, an upper bound on the depth the raster pass leaves there, object by object. An
    // object's clearly front-facing triangles are drawn (whatever the device culls) and tile the
    // region they cover without gaps (shared corners, watertight rasterization), so the device
    // covers a pixel centre inside that region with one of them, one that the centre lies in or
    // within kCoverMargin of (the device snaps corners by far less): the largest depth plane of
    // those triangles there bounds the depth drawn. A centre within kCoverMargin of a triangle
    // but outside the region lies within kCoverMargin of the region's boundary, which is made of
    // the edges not shared by two of its triangles that run along them in opposite directions
    // (so lie on either side): such centres are left out.
    std::vector<double> depth(size_t(width) * height, std::numeric_limits<double>::infinity());
    std::vector<double> bound;    // the object's depth bound over its pixel rectangle (-inf: none)
    std::vector<uint8_t> border;  // its pixels near its region's boundary
    std::vector<WindowTriangle> front;
    std::vector<double> slack;  // of each front triangle
    struct Edge {
        std::array<PositionKey, 2> ends;  // by position, the lesser first
        uint32_t a, b;                    // its corners (records), in the same order
        bool reversed;                    // the triangle runs along it from b to a
        bool operator<(const Edge& o) const { return ends < o.ends; }
    };
    std::vector<Edge> edges;
    for (const Object& object : objects) {
        front.clear();
        slack.clear();
        edges.clear();
        for (size_t t = object.range.x; t < size_t(object.range.x) + object.range.y; ++t) {
            const uint32_t* v = &corners[3 * t];
            const WindowCorner &a = window[v[0]], &b = window[v[1]], &c = window[v[2]];
            if (!a.usable || !b.usable || !c.usable) continue;
            if (facing[t] != Facing::Front) continue;
            const WindowTriangle tri = window_triangle(a, b, c);
            const double sl = depth_slack(tri, width, height);
            if (!std::isfinite(sl)) continue;
            front.push_back(tri);
            slack.push_back(sl);
            for (int i = 0; i < 3; ++i) {
                const uint32_t p = v[i], q = v[(i + 1) % 3];
                const PositionKey kp = position_key(scene.host_vertices[p].position);
                const PositionKey kq = position_key(scene.host_vertices[q].position);
                edges.push_back(kq < kp ? Edge{{kq, kp}, q, p, true} : Edge{{kp, kq}, p, q, false});
            }
        }
        if (front.empty()) continue;
        double lo_x = front[0].lo_x, hi_x = front[0].hi_x, lo_y = front[0].lo_y, hi_y = front[0].hi_y;
        for (const WindowTriangle& t : front) {
            lo_x = std::min(lo_x, t.lo_x);
            hi_x = std::max(hi_x, t.hi_x);
            lo_y = std::min(lo_y, t.lo_y);
            hi_y = std::max(hi_y, t.hi_y);
        }
        const PixelRect r = pixel_rect(lo_x, hi_x, lo_y, hi_y, kCoverMargin, width, height);
        if (r.empty()) continue;
        const size_t rw = size_t(r.x1 - r.x0 + 1), rh = size_t(r.y1 - r.y0 + 1);
        bound.assign(rw * rh, -std::numeric_limits<double>::infinity());
        border.assign(rw * rh, 0);
        for (size_t i = 0; i < front.size(); ++i) {
            const WindowTriangle& t = front[i];
            const PixelRect tr = pixel_rect(t.lo_x, t.hi_x, t.lo_y, t.hi_y, kCoverMargin, width, height);
            for (int y = tr.y0; y <= tr.y1; ++y)
                for (int x = tr.x0; x <= tr.x1; ++x) {
                    const double px = x + 0.5, py = y + 0.5;
                    if (!within_margin(t, px, py)) continue;
                    double& d = bound[size_t(y - r.y0) * rw + size_t(x - r.x0)];
                    d = std::max(d, depth_at(t, px, py) + slack[i]);
                }
        }
        // The boundary: edges not shared by exactly two front triangles running opposite ways.
        std::sort(edges.begin(), edges.end());
        for (size_t i = 0; i < edges.size();) {
            size_t j = i;
            while (j < edges.size() && edges[j].ends == edges[i].ends) ++j;
            if (j - i != 2 || edges[i].reversed == edges[i + 1].reversed) {
                const WindowCorner &a = window[edges[i].a], &b = window[edges[i].b];
                const PixelRect er = pixel_rect(std::min(a.x, b.x), std::max(a.x, b.x), std::min(a.y, b.y),
                                                std::max(a.y, b.y), kCoverMargin, width, height);
                for (int y = std::max(er.y0, r.y0); y <= std::min(er.y1, r.y1); ++y)
                    for (int x = std::max(er.x0, r.x0); x <= std::min(er.x1, r.x1); ++x)
                        if (segment_distance(x + 0.5, y + 0.5, a.x, a.y, b.x, b.y) <= kCoverMargin)
                            border[size_t(y - r.y0) * rw + size_t(x - r.x0)] = 1;
            }
            i = j;
        }
        for (size_t y = 0; y < rh; ++y)
            for (size_t x = 0; x < rw; ++x) {
                const size_t k = y * rw + x;
                if (border[k] || !(bound[k] > -std::numeric_limits<double>::infinity())) continue;
                double& d = depth[(size_t(r.y0) + y) * width + size_t(r.x0) + x];
                d = std::min(d, bound[k]);
            }
    }

    // An object is hidden where, at every pixel centre in or within kCoverMargin of one of its
    // triangles (whatever their facing), the bound above lies in front of that triangle's depth
    // plane less its slack: no fragment of it passes the depth test. One with no such pixel
    // centre has no fragment at all.
    std::vector<uint8_t> hidden(objects.size(), 0);
    for (size_t k = scene.enclosure_triangles > 0 ? 1 : 0; k < objects.size(); ++k) {
        const UVec4& range = objects[k].range;
        bool behind = range.y > 0;
        for (size_t t = range.x; t < size_t(range.x) + range.y && behind; ++t) {
            const WindowCorner &a = window[corners[3 * t]], &b = window[corners[3 * t + 1]],
                               &c = window[corners[3 * t + 2]];
            if (!a.usable || !b.usable || !c.usable) {
                behind = false;
                break;
            }
            const WindowTriangle tri = window_triangle(a, b, c);
            const double slack = depth_slack(tri, width, height);
            if (!std::isfinite(slack)) {
                behind = false;
                break;
            }
            const PixelRect r = pixel_rect(tri.lo_x, tri.hi_x, tri.lo_y, tri.hi_y, kCoverMargin, width, height);
            for (int y = r.y0; y <= r.y1 && behind; ++y)
                for (int x = r.x0; x <= r.x1 && behind; ++x) {
                    const double px = x + 0.5, py = y + 0.5;
                    if (!near_triangle(tri, px, py)) continue;
                    behind = depth[size_t(y) * width + size_t(x)] < depth_at(tri, px, py) - slack;
                }
        }
        hidden[k] = behind ? 1 : 0;
    }
    return hidden;
}

}  // namespace hvk
