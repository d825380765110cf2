#include "bvh.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "check.hpp"

namespace hvk {

namespace {
constexpr int kBins = 16;
constexpr float kInf = std::numeric_limits<float>::infinity();

struct Box {
    float lo[3] = {kInf, kInf, kInf};
    float hi[3] = {-kInf, -kInf, -kInf};
    void grow(const float* p) {
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], p[a]);
            hi[a] = std::max(hi[a], p[a]);
        }
    }
    void grow(const Box& b) {
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], b.lo[a]);
            hi[a] = std::max(hi[a], b.hi[a]);
        }
    }
    float area() const {
        const float dx = hi[0] - lo[0], dy = hi[1] - lo[1], dz = hi[2] - lo[2];
        return dx < 0 ? 0.0f : dx * dy + dy * dz + dz * dx;
    }
};

// A build node: interior if count == 0 (children at `left`, `left + 1`), else a leaf of
// `count` triangles starting at `first` in the order array.
struct BuildNode {
    Box box;
    uint32_t left_or_first = 0;
    uint32_t count = 0;
    uint32_t depth = 1;
};

struct Builder {
    std::vector<Box> tri_box;
    std::vector<std::array<float, 3>> centroid;
    std::vector<uint32_t> order;
    std::vector<BuildNode> nodes;

    Box bounds(uint32_t first, uint32_t count) const {
        Box b;
        for (uint32_t i = first; i < first + count; ++i) b.grow(tri_box[order[i]]);
        return b;
    }

    // Best binned-SAH split of [first, first + count): axis and bin boundary, or axis -1.
    struct Split {
        int axis = -1;
        int bin = 0;
        float cost = kInf;
        float lo = 0, scale = 0;
    };
    Split find_split(const BuildNode& node) const {
        Box cb;  // centroid bounds decide the bins
        for (uint32_t i = node.left_or_first; i < node.left_or_first + node.count; ++i)
            cb.grow(centroid[order[i]].data());
        Split best;
        for (int a = 0; a < 3; ++a) {
            const float extent = cb.hi[a] - cb.lo[a];
            if (!(extent > 0)) continue;
            const float scale = kBins / extent;
            std::array<Box, kBins> bin_box;
            std::array<uint32_t, kBins> bin_count{};
            for (uint32_t i = node.left_or_first; i < node.left_or_first + node.count; ++i) {
                const uint32_t t = order[i];
                const int b = std::min(kBins - 1, int((centroid[t][a] - cb.lo[a]) * scale));
                bin_count[b]++;
                bin_box[b].grow(tri_box[t]);
            }
            // Sweep: areas and counts left of each boundary, then right of it.
            std::array<float, kBins - 1> left_area, right_area;
            std::array<uint32_t, kBins - 1> left_n, right_n;
            Box lb, rb;
            uint32_t ln = 0, rn = 0;
            for (int i = 0; i < kBins - 1; ++i) {
                lb.grow(bin_box[i]);
                ln += bin_count[i];
                left_area[i] = lb.area();
                left_n[i] = ln;
                rb.grow(bin_box[kBins - 1 - i]);
                rn += bin_count[kBins - 1 - i];
                right_area[kBins - 2 - i] = rb.area();
                right_n[kBins - 2 - i] = rn;
            }
            for (int i = 0; i < kBins - 1; ++i) {
                if (left_n[i] == 0 || right_n[i] == 0) continue;
                const float cost = left_area[i] * float(left_n[i]) + right_area[i] * float(right_n[i]);
                if (cost < best.cost) best = {a, i + 1, cost, cb.lo[a], scale};
            }
        }
        return best;
    }

    void subdivide(uint32_t root) {
        std::vector<uint32_t> todo{root};
        while (!todo.empty()) {
            const uint32_t ni = todo.back();
            todo.pop_back();
            BuildNode node = nodes[ni];
            if (node.count <= 2) continue;
            const Split s = find_split(node);
            // SAH with traversal cost 1 and intersection cost 1, relative to the node's area.
            const float parent_area = node.box.area();
            const float split_cost = parent_area > 0 ? 1.0f + s.cost / parent_area : kInf;
            uint32_t mid;
            if (s.axis >= 0 && (split_cost < float(node.count) || node.count > kBvhMaxLeaf)) {
                auto begin = order.begin() + node.left_or_first, end = begin + node.count;
                mid = uint32_t(std::partition(begin, end,
                                              [&](uint32_t t) {
                                                  return std::min(kBins - 1,
                                                                  int((centroid[t][s.axis] - s.lo) * s.scale)) < s.bin;
                                              }) -
                               order.begin());
            } else if (node.count > kBvhMaxLeaf) {
                // No usable split (every centroid equal, e.g. identical triangles): halve by index,
                // which still bounds the depth by log2(count).
                mid = node.left_or_first + node.count / 2;
            } else {
                continue;  // a leaf: splitting costs more than it saves
            }
            const uint32_t left_count = mid - node.left_or_first;
            const uint32_t li = uint32_t(nodes.size());
            BuildNode l, r;
            l.left_or_first = node.left_or_first;
            l.count = left_count;
            l.box = bounds(l.left_or_first, l.count);
            l.depth = node.depth + 1;
            r.left_or_first = mid;
            r.count = node.count - left_count;
            r.box = bounds(r.left_or_first, r.count);
            r.depth = node.depth + 1;
            if (l.depth > kBvhMaxDepth)
                fail(HVK_ERROR_UNSUPPORTED, "BVH would be deeper than the traversal stack allows (" +
                                                std::to_string(kBvhMaxDepth) + " levels)");
            nodes.push_back(l);
            nodes.push_back(r);
            nodes[ni].left_or_first = li;
            nodes[ni].count = 0;
            todo.push_back(li);
            todo.push_back(li + 1);
        }
    }
};

// Boxes are padded outward by a few ulps of their largest coordinate, so rounding in the
// device's slab test can never cull a triangle that the exact triangle test would hit.
Vec4 padded(const float* v, float magnitude, float sign, uint32_t w) {
    const float pad = 4.0f * std::numeric_limits<float>::epsilon() * magnitude;
    Vec4 out{v[0] + sign * pad, v[1] + sign * pad, v[2] + sign * pad, 0.0f};
    std::memcpy(&out.w, &w, sizeof w);
    return out;
}
}  // namespace

Bvh build_bvh(const std::vector<ShadowTriangle>& tris, uint32_t first, uint32_t count) {
    const auto t0 = std::chrono::steady_clock::now();
    Bvh bvh;
    Builder b;
    b.tri_box.resize(count);
    b.centroid.resize(count);
    b.order.resize(count);
    for (uint32_t i = 0; i < count; ++i) {
        const ShadowTriangle& t = tris[first + i];
        const float v0[3] = {t.v0.x, t.v0.y, t.v0.z};
        const float v1[3] = {t.v0.x + t.e1.x, t.v0.y + t.e1.y, t.v0.z + t.e1.z};
        const float v2[3] = {t.v0.x + t.e2.x, t.v0.y + t.e2.y, t.v0.z + t.e2.z};
        Box box;
        box.grow(v0);
        box.grow(v1);
        box.grow(v2);
        b.tri_box[i] = box;
        for (int a = 0; a < 3; ++a) b.centroid[i][a] = 0.5f * (box.lo[a] + box.hi[a]);
        b.order[i] = i;
    }
    b.nodes.reserve(2 * size_t(count / 2 + 1));
    BuildNode root;
    root.count = count;
    root.box = b.bounds(0, count);
    b.nodes.push_back(root);
    if (count > 0) b.subdivide(0);

    // Device layout: one BvhNode per interior build node, in depth-first order. A child reference
    // is a node index, or kBvhLeafBit | first triangle for a leaf, whose count sits in max.w.
    std::vector<uint32_t> device_index(b.nodes.size(), UINT32_MAX);
    std::vector<uint32_t> stack{0};
    uint32_t next = 0;
    while (!stack.empty()) {
        const uint32_t n = stack.back();
        stack.pop_back();
        if (b.nodes[n].count > 0 && n != 0) continue;  // leaves live inside their parent's node
        device_index[n] = next++;
        if (b.nodes[n].count == 0) {
            stack.push_back(b.nodes[n].left_or_first + 1);
            stack.push_back(b.nodes[n].left_or_first);
        }
    }
    bvh.nodes.resize(next);
    auto child = [&](const BuildNode& c, Vec4& lo, Vec4& hi, uint32_t index) {
        float magnitude = 0;
        for (int a = 0; a < 3; ++a) magnitude = std::max({magnitude, std::fabs(c.box.lo[a]), std::fabs(c.box.hi[a])});
        const uint32_t ref = c.count > 0 ? kBvhLeafBit | (c.left_or_first + first) : device_index[index];
        lo = padded(c.box.lo, magnitude, -1.0f, ref);
        hi = padded(c.box.hi, magnitude, 1.0f, c.count);
    };
    for (uint32_t n = 0; n < b.nodes.size(); ++n) {
        if (device_index[n] == UINT32_MAX) continue;
        BvhNode& out = bvh.nodes[device_index[n]];
        const BuildNode& node = b.nodes[n];
        if (node.count > 0 || count == 0) {  // the root is a leaf: its sibling is an empty leaf
            child(node, out.left_min, out.left_max, n);
            const float origin[3] = {0, 0, 0};
            out.right_min = padded(origin, 0, 0, kBvhLeafBit);
            out.right_max = padded(origin, 0, 0, 0);
            bvh.stats.leaves++;
            continue;
        }
        const uint32_t l = node.left_or_first;
        child(b.nodes[l], out.left_min, out.left_max, l);
        child(b.nodes[l + 1], out.right_min, out.right_max, l + 1);
        bvh.stats.leaves += (b.nodes[l].count > 0) + (b.nodes[l + 1].count > 0);
    }
    for (const BuildNode& n : b.nodes) bvh.stats.depth = std::max(bvh.stats.depth, n.depth);
    bvh.order.resize(count);
    for (uint32_t i = 0; i < count; ++i) bvh.order[i] = first + b.order[i];
    bvh.stats.nodes = next;
    bvh.stats.bytes = uint64_t(next) * sizeof(BvhNode) + uint64_t(count) * (sizeof(ShadowTriangle) + sizeof(uint32_t));
    bvh.stats.build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return bvh;
}

}  // namespace hvk
