// BVH over triangles, built on the host: binned SAH (Wald 2007, "On fast Construction of
// SAH-based Bounding Volume Hierarchies"), 16 bins per axis, leaves of a few triangles.
// Laid out for the device as two child boxes per 64-byte node (Aila & Laine 2009; tinybvh's
// BVH_GPU): one node fetch gives both children, so each traversal step is one node read.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "hvk_constants.h"
#include "layouts.hpp"

namespace hvk {

// Deepest tree the device traversal's fixed stack can walk: each level pushes at most one
// node, so a tree of depth <= kBvhMaxDepth never overflows it. The builder refuses deeper trees.
constexpr uint32_t kBvhMaxDepth = HVK_BVH_STACK;
constexpr uint32_t kBvhMaxLeaf = 8;  // SAH may stop splitting up to this size, never beyond
// The SAH's cost of a traversal step against a triangle test's 1. On lavapipe a step of the walk
// costs more than a triangle test: 2 gave 0.92x, 0.92x, 1.01x the shadow pass of 1 at thesis steps 5,
// 7, 10 (fewer, fuller leaves: box tests per ray 12.1 -> 11.2 at step 5, 31.5 -> 29.5 at step 10;
// docs/decisions.md, "The BVH's SAH traversal cost").
constexpr float kSahTraversalCost = 2.0f;
constexpr uint32_t kBvhLeafBit = HVK_BVH_LEAF_BIT;  // marks a child reference as a leaf (see BvhNode)

// What the SAH weighs a box by (hvk_config.bvh_sah): the chance that a ray meets it, up to a
// factor every box shares. Surface area for rays of every direction; for shadow rays, which all
// run to one light, the box's solid angle seen from the light (bvh.cpp).
struct SahMeasure {
    uint32_t kind = HVK_BVH_SAH_SURFACE;
    std::array<float, 4> light{};  // HVK_BVH_SAH_LIGHT: the light ball's centre xyz and radius
    bool operator==(const SahMeasure& o) const { return kind == o.kind && light == o.light; }
    bool operator!=(const SahMeasure& o) const { return !(*this == o); }
};

// What a scene's device BVH is built for: the SAH's measure and, where the light-backface skip
// applies (light_backfaces.hpp), the light ball whose back faces the tree leaves out.
struct BvhRecipe {
    SahMeasure measure;
    bool light_backfaces = false;
    std::array<float, 4> light{};  // with light_backfaces: the ball's centre xyz and radius
    bool operator==(const BvhRecipe& o) const {
        return measure == o.measure && light_backfaces == o.light_backfaces && (!light_backfaces || light == o.light);
    }
    bool operator!=(const BvhRecipe& o) const { return !(*this == o); }
};

struct BvhStats {
    double build_ms = 0;
    uint32_t nodes = 0;  // device nodes (interior nodes)
    uint32_t leaves = 0;
    uint32_t depth = 0;            // root = 1
    uint32_t duplicates = 0;       // exact copies of another input triangle, left out of the leaves
    uint32_t light_backfaces = 0;  // faces the light-backface skip left out (light_backfaces.hpp)
    uint64_t bytes = 0;            // device bytes: nodes + reordered triangles + ids (threaded entries: bvh_cache.cpp)
};

struct Bvh {
    std::vector<BvhNode> nodes;   // nodes[0] is the root
    std::vector<uint32_t> order;  // leaf order -> original triangle index; one entry per distinct triangle
    BvhStats stats;
};

// Builds over triangles [first, first + count) of `tris` (v0, v1, v2 records). `order` holds
// original indices, each distinct triangle once (of exact duplicates, the lowest index); leaf
// triangle references in the nodes are positions in `order` offset by `first` (the caller keeps
// triangles [0, first) in place, unsorted, in front of them).
Bvh build_bvh(const std::vector<ShadowTriangle>& tris, uint32_t first, uint32_t count, const SahMeasure& measure);

}  // namespace hvk
