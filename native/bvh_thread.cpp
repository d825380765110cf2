#include "bvh_thread.hpp"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "bvh.hpp"
#include "check.hpp"
#include "hvk_constants.h"

namespace hvk {

namespace {
uint32_t bits(float f) {
    uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    return u;
}
void set_bits(float& f, uint32_t u) { std::memcpy(&f, &u, sizeof u); }

bool is_leaf(const Vec4& lo) { return (bits(lo.w) & HVK_BVH_LEAF_BIT) != 0; }
bool is_empty_leaf(const Vec4& lo, const Vec4& hi) { return is_leaf(lo) && bits(hi.w) == 0; }

float distance2(const Vec4& lo, const Vec4& hi, const std::array<float, 3>& p) {
    const float d[3] = {0.5f * (lo.x + hi.x) - p[0], 0.5f * (lo.y + hi.y) - p[1], 0.5f * (lo.z + hi.z) - p[2]};
    return d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
}

// A device may flush a subnormal result to zero: a coordinate is a lower (upper) bound only if it
// is one either way.
bool at_most(float c, float bound) { return c <= bound && (c == 0 || std::fabs(c) >= FLT_MIN || 0 <= bound); }
bool at_least(float c, float bound) { return c >= bound && (c == 0 || std::fabs(c) >= FLT_MIN || 0 >= bound); }

// The grid over the root box: index HVK_BVH_THREAD_GRID_MAX reaches its top. The step is 0 on a
// flat axis (every coordinate there is the origin) and otherwise normal, so that index * step is 0
// or normal too.
BvhThreadGrid make_grid(const Vec4& lo, const Vec4& hi) {
    BvhThreadGrid g;
    const float l[3] = {lo.x, lo.y, lo.z}, h[3] = {hi.x, hi.y, hi.z};
    for (int i = 0; i < 3; ++i) {
        g.origin[i] = l[i];
        if (!(h[i] > l[i])) continue;
        float step = std::max(float((double(h[i]) - double(l[i])) / HVK_BVH_THREAD_GRID_MAX), FLT_MIN);
        while (!at_least(grid_coordinate(l[i], step, HVK_BVH_THREAD_GRID_MAX), h[i]))
            step = std::nextafter(step, std::numeric_limits<float>::infinity());
        g.step[i] = step;
    }
    return g;
}

// The largest index whose coordinate is at most `lo`, the smallest at least `hi`.
uint32_t low_index(float origin, float step, float lo) {
    const double guess = step > 0 ? std::floor((double(lo) - origin) / step) : 0.0;
    uint32_t q = uint32_t(std::clamp(guess, 0.0, double(HVK_BVH_THREAD_GRID_MAX)));
    while (q > 0 && !at_most(grid_coordinate(origin, step, q), lo)) --q;
    while (q < HVK_BVH_THREAD_GRID_MAX && at_most(grid_coordinate(origin, step, q + 1), lo)) ++q;
    if (!at_most(grid_coordinate(origin, step, q), lo))
        fail(HVK_ERROR_INVALID_ARGUMENT, "BVH box outside its root's box");
    return q;
}
uint32_t high_index(float origin, float step, float hi) {
    const double guess = step > 0 ? std::ceil((double(hi) - origin) / step) : 0.0;
    uint32_t q = uint32_t(std::clamp(guess, 0.0, double(HVK_BVH_THREAD_GRID_MAX)));
    while (q < HVK_BVH_THREAD_GRID_MAX && !at_least(grid_coordinate(origin, step, q), hi)) ++q;
    while (q > 0 && at_least(grid_coordinate(origin, step, q - 1), hi)) --q;
    if (!at_least(grid_coordinate(origin, step, q), hi))
        fail(HVK_ERROR_INVALID_ARGUMENT, "BVH box outside its root's box");
    return q;
}

BvhThreadEntry quantize(const BvhThreadGrid& g, const Vec4& lo, const Vec4& hi) {
    BvhThreadEntry e{};
    const float l[3] = {lo.x, lo.y, lo.z}, h[3] = {hi.x, hi.y, hi.z};
    for (int i = 0; i < 3; ++i)
        e.box[i] = low_index(g.origin[i], g.step[i], l[i]) | high_index(g.origin[i], g.step[i], h[i]) << 16;
    return e;
}

struct Threader {
    std::vector<BvhNode>& nodes;
    const std::array<float, 3>& light;
    uint32_t base;  // texel of entry 0: behind the nodes
    BvhThreadGrid grid;
    std::vector<BvhThreadEntry> out;
    std::vector<bool> reached;  // by node: each is one parent's child, once

    uint32_t texel(size_t entry) const { return base + uint32_t(entry); }

    // Node n's children, nearer the light first (an empty leaf, the root leaf's sibling, left out).
    void children(uint32_t n, uint32_t depth) {
        BvhNode& node = nodes[n];
        const bool left_first =
            distance2(node.left_min, node.left_max, light) <= distance2(node.right_min, node.right_max, light);
        child(n, depth, left_first ? node.left_min : node.right_min, left_first ? node.left_max : node.right_max);
        child(n, depth, left_first ? node.right_min : node.left_min, left_first ? node.right_max : node.left_max);
    }

    // The entry of one child slot and, for an interior child, its subtree; its skip, the texel
    // behind the subtree, once that is written (recursion depth <= kBvhMaxDepth).
    void child(uint32_t parent, uint32_t depth, const Vec4& lo, Vec4& hi) {
        if (is_empty_leaf(lo, hi)) return;
        const size_t entry = out.size();
        out.push_back(quantize(grid, lo, hi));
        if (is_leaf(lo)) {
            const uint32_t first = bits(lo.w) & ~HVK_BVH_LEAF_BIT, count = bits(hi.w);
            if (first > HVK_BVH_THREAD_FIRST_MASK || count > (~0u >> (HVK_BVH_THREAD_COUNT_SHIFT + 1)))
                fail(HVK_ERROR_INVALID_ARGUMENT, "BVH leaf of " + std::to_string(count) + " triangles from " +
                                                     std::to_string(first) + " does not fit a threaded entry");
            out[entry].ref = HVK_BVH_LEAF_BIT | count << HVK_BVH_THREAD_COUNT_SHIFT | first;
            return;
        }
        set_bits(hi.w, texel(entry));
        // What the builder guarantees, checked for nodes handed in through hvk_bvh_thread: children
        // numbered after their parent, each node one parent's, no deeper than the walks' stack.
        const uint32_t n = bits(lo.w);
        if (n <= parent || n >= nodes.size() || reached[n])
            fail(HVK_ERROR_INVALID_ARGUMENT, "BVH node " + std::to_string(parent) + " names child " +
                                                 std::to_string(n) + ", not a later node of its own");
        if (depth + 1 > kBvhMaxDepth)
            fail(HVK_ERROR_INVALID_ARGUMENT, "BVH deeper than " + std::to_string(kBvhMaxDepth) + " levels");
        reached[n] = true;
        children(n, depth + 1);
        out[entry].ref = texel(out.size());
    }
};
}  // namespace

float grid_coordinate(float origin, float step, uint32_t index) {
    volatile float scaled = float(index) * step;  // volatile: no fused multiply-add, as `precise` in bvh.glsl
    return origin + scaled;
}

ThreadedBvh thread_bvh(std::vector<BvhNode>& nodes, const std::array<float, 3>& light) {
    if (nodes.empty()) return {};
    // The root entry: the box of the root's children (a conservative bound of every leaf below).
    const BvhNode& root = nodes[0];
    const bool right = !is_empty_leaf(root.right_min, root.right_max);
    if (is_empty_leaf(root.left_min, root.left_max) && !right) return {};  // no triangles
    Vec4 lo = root.left_min, hi = root.left_max;
    if (right) {
        lo = {std::min(lo.x, root.right_min.x), std::min(lo.y, root.right_min.y), std::min(lo.z, root.right_min.z), 0};
        hi = {std::max(hi.x, root.right_max.x), std::max(hi.y, root.right_max.y), std::max(hi.z, root.right_max.z), 0};
    }
    Threader t{nodes, light, 4 * uint32_t(nodes.size()), make_grid(lo, hi), {}, std::vector<bool>(nodes.size(), false)};
    t.out.push_back(quantize(t.grid, lo, hi));
    t.children(0, 1);
    t.out[0].ref = t.texel(t.out.size());
    return {std::move(t.out), t.grid};
}

}  // namespace hvk
