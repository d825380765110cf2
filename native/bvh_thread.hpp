// The BVH threaded for the any-hit rays' order-free walk (layouts.hpp BvhThreadEntry; Smits 1998,
// "Efficiency issues for ray tracing": skip pointers instead of a stack). The tree is the built one;
// only the order its entries are walked in depends on the light, so a configuration with another
// light threads the same tree again (milliseconds) instead of building it.
#pragma once
#include <array>
#include <vector>

#include "layouts.hpp"

namespace hvk {

// The grid the entries' boxes are quantized to: origin + float(index) * step, index in
// [0, HVK_BVH_THREAD_GRID_MAX] on each axis, covering the root entry's box.
struct BvhThreadGrid {
    std::array<float, 3> origin{}, step{};
};

struct ThreadedBvh {
    std::vector<BvhThreadEntry> entries;
    BvhThreadGrid grid;
};

// Entries depth first from a root entry whose box bounds the root's children, every box its node's
// quantized outward: the grid box holds the node box's bits, as bvh.glsl computes it. Of two
// children, the one whose box centre lies nearer `light` is walked first: an any-hit walk stops at
// its first blocker, and counted on the thesis room (results/bvh-thread-order-counts.csv) that
// child holds one more often. Writes each interior child's entry texel into its max.w in `nodes`
// (where bundle traversal reads its entry). No entries for a tree without triangles.
ThreadedBvh thread_bvh(std::vector<BvhNode>& nodes, const std::array<float, 3>& light);

// A grid coordinate as bvh.glsl forms it (two roundings, no fused multiply-add).
float grid_coordinate(float origin, float step, uint32_t index);

}  // namespace hvk
