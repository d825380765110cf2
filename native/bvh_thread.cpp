#include "bvh_thread.hpp"

#include <algorithm>
#include <cstring>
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

struct Threader {
    std::vector<BvhNode>& nodes;
    const std::array<float, 3>& light;
    uint32_t base;  // texel of entry 0: behind the nodes
    std::vector<BvhThreadEntry> out;
    std::vector<bool> reached;  // by node: each is one parent's child, once

    uint32_t texel(size_t entry) const { return base + 2 * uint32_t(entry); }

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
        out.push_back({lo, hi});
        if (is_leaf(lo)) return;
        set_bits(out[entry].max.w, 0);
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
        set_bits(out[entry].min.w, texel(out.size()));
    }
};
}  // namespace

std::vector<BvhThreadEntry> thread_bvh(std::vector<BvhNode>& nodes, const std::array<float, 3>& light) {
    Threader t{nodes, light, 4 * uint32_t(nodes.size()), {}, std::vector<bool>(nodes.size(), false)};
    if (nodes.empty()) return {};
    // The root entry: the box of the root's children (a conservative bound of every leaf below).
    const BvhNode& root = nodes[0];
    BvhThreadEntry r{};
    const bool right = !is_empty_leaf(root.right_min, root.right_max);
    if (is_empty_leaf(root.left_min, root.left_max) && !right) return {};  // no triangles
    r.min = root.left_min;
    r.max = root.left_max;
    if (right) {
        r.min = {std::min(r.min.x, root.right_min.x), std::min(r.min.y, root.right_min.y),
                 std::min(r.min.z, root.right_min.z), 0};
        r.max = {std::max(r.max.x, root.right_max.x), std::max(r.max.y, root.right_max.y),
                 std::max(r.max.z, root.right_max.z), 0};
    }
    set_bits(r.min.w, 0);
    set_bits(r.max.w, 0);
    t.out.push_back(r);
    t.children(0, 1);
    set_bits(t.out[0].min.w, t.texel(t.out.size()));
    return std::move(t.out);
}

}  // namespace hvk
