// The BVH threaded for the any-hit rays' order-free walk (layouts.hpp BvhThreadEntry; Smits 1998,
// "Efficiency issues for ray tracing": skip pointers instead of a stack). The tree is the built one;
// only the order its entries are walked in depends on the light, so a configuration with another
// light threads the same tree again (milliseconds) instead of building it.
#pragma once
#include <array>
#include <vector>

#include "layouts.hpp"

namespace hvk {

// Entries depth first from a root entry whose box bounds the root's children, every box with the
// bits of its copy in `nodes`. Of two children, the one whose box centre lies nearer `light` is
// walked first: an any-hit walk stops at its first blocker, and counted on the thesis room
// (results/bvh-thread-order-counts.csv) that child holds one more often. Writes each interior child's entry texel into
// its max.w in `nodes` (where bundle traversal reads its entry). Empty for a tree without triangles.
std::vector<BvhThreadEntry> thread_bvh(std::vector<BvhNode>& nodes, const std::array<float, 3>& light);

}  // namespace hvk
