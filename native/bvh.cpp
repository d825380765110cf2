#include "bvh.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <string>
#include <thread>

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

// A box's solid angle seen from the light's centre, in the small-box limit: its area projected
// along the direction u from the light, |u.x| dy dz + |u.y| dz dx + |u.z| dx dy, over the squared
// distance. Shadow rays all end on the light ball, so this is how many of them a box is in the way
// of (the ray distribution heuristic of Bittner & Havran 2009, "RDH: ray distribution heuristic for
// construction of spatial data structures", for rays that share an end). A box nearer the light
// than its radius counts at the radius, where every direction meets the ball; a small share of its
// mean projection (area() / 2) keeps a flat box seen edge-on from weighing nothing. No box weighs
// more than the whole sphere, which one around the light's centre does: the weight stays finite
// for a point light anywhere, even at a box's centre.
double light_solid_angle(const Box& b, const std::array<float, 4>& light) {
    constexpr double kSphere = 4.0 * 3.14159265358979323846;
    double d[3], dist2 = 0;
    bool around = true;
    for (int a = 0; a < 3; ++a) {
        d[a] = 0.5 * (double(b.lo[a]) + double(b.hi[a])) - double(light[a]);
        dist2 += d[a] * d[a];
        around = around && b.lo[a] <= light[a] && light[a] <= b.hi[a];
    }
    const double ex[3] = {double(b.hi[0]) - b.lo[0], double(b.hi[1]) - b.lo[1], double(b.hi[2]) - b.lo[2]};
    if (ex[0] < 0) return 0;
    if (around) return kSphere;
    // outside the box, so dist2 > 0: the centre is not the light
    const double mean = 0.5 * (ex[0] * ex[1] + ex[1] * ex[2] + ex[2] * ex[0]);
    const double inv = 1.0 / std::sqrt(dist2);
    const double seen = std::fabs(d[0]) * inv * ex[1] * ex[2] + std::fabs(d[1]) * inv * ex[2] * ex[0] +
                        std::fabs(d[2]) * inv * ex[0] * ex[1];
    constexpr double kIsotropicShare = 1.0 / 64;
    const double radius2 = double(light[3]) * light[3];
    return std::min(kSphere, (seen + kIsotropicShare * mean) / std::max(dist2, radius2));
}

// A build node: interior if count == 0 (children at `left`, `left + 1`), else a leaf of
// `count` triangles starting at `first` in the order array.
struct BuildNode {
    Box box;
    Box centroids;  // decides the bins
    uint32_t left_or_first = 0;
    uint32_t count = 0;
    uint32_t depth = 1;
    bool distinct = false;  // known to hold no exact duplicates (so neither do its descendants)
};

// Exact duplicates compare equal here: the same v0, v1, v2 bits (-0 and +0 differ, which only
// keeps a duplicate, never drops a distinct triangle).
int compare_triangles(const ShadowTriangle& a, const ShadowTriangle& b) {
    const float ka[9] = {a.v0.x, a.v0.y, a.v0.z, a.v1.x, a.v1.y, a.v1.z, a.v2.x, a.v2.y, a.v2.z};
    const float kb[9] = {b.v0.x, b.v0.y, b.v0.z, b.v1.x, b.v1.y, b.v1.z, b.v2.x, b.v2.y, b.v2.z};
    return std::memcmp(ka, kb, sizeof ka);
}

struct Builder {
    const ShadowTriangle* tris = nullptr;  // the input, indexed by `order` entries
    SahMeasure measure;
    std::vector<Box> tri_box;
    std::vector<std::array<float, 3>> centroid;
    std::vector<uint32_t> order;
    std::vector<BuildNode> nodes;

    // What the SAH weighs box b by (SahMeasure).
    double weight(const Box& b) const {
        return measure.kind == HVK_BVH_SAH_LIGHT ? light_solid_angle(b, measure.light) : double(b.area());
    }

    // Box of the triangles and box of their centroids, by a scan (the root, and index splits).
    void bounds(uint32_t first, uint32_t count, Box& box, Box& centroids) const {
        for (uint32_t i = first; i < first + count; ++i) {
            box.grow(tri_box[i]);
            centroids.grow(centroid[i].data());
        }
    }

    // Boxes and centroids move with their triangle, so every pass over a node reads memory in
    // order instead of gathering through `order`.
    void swap_triangles(uint32_t a, uint32_t b) {
        std::swap(order[a], order[b]);
        std::swap(tri_box[a], tri_box[b]);
        std::swap(centroid[a], centroid[b]);
    }

    // Node range [first, first + count) with every centroid equal: an exact duplicate can never
    // change an any-hit or closest-hit answer, yet a ray through the shared box would test every
    // copy (a million identical triangles: a million tests, past lavapipe's loop cap). Keeps the
    // first copy of each triangle (by input index) at the front and returns how many; the others
    // go behind them, where no leaf will reference them (build_bvh drops them from the order).
    uint32_t keep_distinct(uint32_t first, uint32_t count) {
        std::vector<uint32_t> idx(count);
        for (uint32_t k = 0; k < count; ++k) idx[k] = first + k;
        std::sort(idx.begin(), idx.end(), [&](uint32_t a, uint32_t b) {
            const int c = compare_triangles(tris[order[a]], tris[order[b]]);
            return c != 0 ? c < 0 : order[a] < order[b];
        });
        std::vector<uint32_t> kept, dropped;
        for (uint32_t k = 0; k < count; ++k) {
            const bool repeat = k > 0 && compare_triangles(tris[order[idx[k]]], tris[order[idx[k - 1]]]) == 0;
            (repeat ? dropped : kept).push_back(idx[k]);
        }
        if (dropped.empty()) return count;
        kept.insert(kept.end(), dropped.begin(), dropped.end());
        std::vector<uint32_t> o(count);
        std::vector<Box> bx(count);
        std::vector<std::array<float, 3>> c(count);
        for (uint32_t k = 0; k < count; ++k) {
            o[k] = order[kept[k]];
            bx[k] = tri_box[kept[k]];
            c[k] = centroid[kept[k]];
        }
        std::copy(o.begin(), o.end(), order.begin() + first);
        std::copy(bx.begin(), bx.end(), tri_box.begin() + first);
        std::copy(c.begin(), c.end(), centroid.begin() + first);
        return count - uint32_t(dropped.size());
    }

    // Best binned-SAH split of the node: axis and bin boundary (axis -1: none), with both
    // children's boxes and centroid boxes taken from the bins, so no child needs a rescan.
    struct Split {
        int axis = -1;
        int bin = 0;
        double cost = kInf;
        float lo = 0, scale = 0;
        Box left, right;
    };
    Split find_split(const BuildNode& node) const {
        const Box& cb = node.centroids;
        std::array<float, 3> scale{};
        for (int a = 0; a < 3; ++a) {
            const float extent = cb.hi[a] - cb.lo[a];
            scale[a] = extent > 0 ? kBins / extent : 0.0f;
        }
        // One pass over the node's triangles bins all three axes.
        std::array<std::array<Box, kBins>, 3> bin_box;
        std::array<std::array<uint32_t, kBins>, 3> bin_count{};
        for (uint32_t i = node.left_or_first; i < node.left_or_first + node.count; ++i) {
            const float* c = centroid[i].data();
            for (int a = 0; a < 3; ++a) {
                const int b = std::min(kBins - 1, int((c[a] - cb.lo[a]) * scale[a]));
                bin_count[a][b]++;
                bin_box[a][b].grow(tri_box[i]);
            }
        }
        Split best;
        for (int a = 0; a < 3; ++a) {
            if (scale[a] == 0.0f) continue;
            // Sweep: boxes and counts left of each boundary, then right of it.
            std::array<Box, kBins - 1> left_box, right_box;
            std::array<uint32_t, kBins - 1> left_n, right_n;
            Box lb, rb;
            uint32_t ln = 0, rn = 0;
            for (int i = 0; i < kBins - 1; ++i) {
                lb.grow(bin_box[a][i]);
                ln += bin_count[a][i];
                left_box[i] = lb;
                left_n[i] = ln;
                const int j = kBins - 1 - i;
                rb.grow(bin_box[a][j]);
                rn += bin_count[a][j];
                right_box[j - 1] = rb;
                right_n[j - 1] = rn;
            }
            for (int i = 0; i < kBins - 1; ++i) {
                if (left_n[i] == 0 || right_n[i] == 0) continue;
                const double cost = weight(left_box[i]) * left_n[i] + weight(right_box[i]) * right_n[i];
                if (cost < best.cost) best = {a, i + 1, cost, cb.lo[a], scale[a], left_box[i], right_box[i]};
            }
        }
        return best;
    }

    // Splits nodes[ni] into two children appended to `out` (true), or leaves it a leaf.
    bool split(std::vector<BuildNode>& out, uint32_t ni) {
        const BuildNode node = out[ni];
        if (node.count <= 2) return false;
        const Split s = find_split(node);
        // SAH with intersection cost 1, relative to the node's weight (kSahTraversalCost: bvh.hpp).
        const double parent_weight = weight(node.box);
        const double split_cost = parent_weight > 0 ? kSahTraversalCost + s.cost / parent_weight : kInf;
        uint32_t mid;
        BuildNode l, r;
        if (s.axis >= 0 && (split_cost < double(node.count) || node.count > kBvhMaxLeaf)) {
            // Partition by bin; the children's centroid boxes grow on the way (the pass
            // touches every triangle anyway), their boxes come from the bins.
            uint32_t i = node.left_or_first, j = node.left_or_first + node.count;
            while (i < j) {
                const float* c = centroid[i].data();
                if (std::min(kBins - 1, int((c[s.axis] - s.lo) * s.scale)) < s.bin) {
                    l.centroids.grow(c);
                    ++i;
                } else {
                    r.centroids.grow(c);
                    swap_triangles(i, --j);
                }
            }
            mid = i;
            l.box = s.left;
            r.box = s.right;
        } else if (node.count > kBvhMaxLeaf) {
            const uint32_t distinct = node.distinct ? node.count : keep_distinct(node.left_or_first, node.count);
            if (distinct < node.count) {  // split again what is left: at most once, none repeat now
                BuildNode& n = out[ni];
                n.count = distinct;
                n.distinct = true;
                n.box = n.centroids = Box{};
                bounds(n.left_or_first, distinct, n.box, n.centroids);
                return split(out, ni);
            }
            l.distinct = r.distinct = true;
            // No usable split (every centroid equal, e.g. triangles around one point): halve by
            // index, which still bounds the depth by log2(count).
            mid = node.left_or_first + node.count / 2;
            bounds(node.left_or_first, mid - node.left_or_first, l.box, l.centroids);
            bounds(mid, node.left_or_first + node.count - mid, r.box, r.centroids);
        } else {
            return false;  // a leaf: splitting costs more than it saves
        }
        l.distinct = r.distinct = l.distinct || node.distinct;
        const uint32_t left_count = mid - node.left_or_first;
        const uint32_t li = uint32_t(out.size());
        l.left_or_first = node.left_or_first;
        l.count = left_count;
        l.depth = node.depth + 1;
        r.left_or_first = mid;
        r.count = node.count - left_count;
        r.depth = node.depth + 1;
        if (l.depth > kBvhMaxDepth)
            fail(HVK_ERROR_UNSUPPORTED,
                 "BVH would be deeper than the traversal stack allows (" + std::to_string(kBvhMaxDepth) + " levels)");
        out.push_back(l);
        out.push_back(r);
        out[ni].left_or_first = li;
        out[ni].count = 0;
        return true;
    }

    void subdivide(std::vector<BuildNode>& out, uint32_t root) {
        std::vector<uint32_t> todo{root};
        while (!todo.empty()) {
            const uint32_t ni = todo.back();
            todo.pop_back();
            if (split(out, ni)) {
                todo.push_back(uint32_t(out.size()) - 2);
                todo.push_back(uint32_t(out.size()) - 1);
            }
        }
    }

    // The root's two subtrees cover disjoint triangle ranges, so on two cores the right one is
    // built on a second thread into its own node list, then appended with its indices shifted.
    // The tree is the same as a sequential build's.
    void build(uint32_t count) {
        constexpr uint32_t kParallelMin = 1u << 14;  // below this a thread costs more than it saves
        if (count < kParallelMin || std::thread::hardware_concurrency() < 2 || !split(nodes, 0)) {
            subdivide(nodes, 0);
            return;
        }
        std::vector<BuildNode> right{nodes[2]};
        std::exception_ptr right_error;
        std::thread worker([&] {
            try {
                subdivide(right, 0);
            } catch (...) {
                right_error = std::current_exception();
            }
        });
        try {
            subdivide(nodes, 1);
        } catch (...) {
            worker.join();
            throw;
        }
        worker.join();
        if (right_error) std::rethrow_exception(right_error);
        const uint32_t shift = uint32_t(nodes.size()) - 1;  // right[k], k >= 1, lands at shift + k
        for (BuildNode& n : right)
            if (n.count == 0) n.left_or_first += shift;
        nodes[2] = right[0];
        nodes.insert(nodes.end(), right.begin() + 1, right.end());
    }

    // Closes the gaps keep_distinct left in `order`: leaves, in range order, get consecutive ranges.
    void drop_unreferenced() {
        std::vector<uint32_t> leaves;
        uint64_t referenced = 0;
        for (uint32_t n = 0; n < nodes.size(); ++n)
            if (nodes[n].count > 0) {
                leaves.push_back(n);
                referenced += nodes[n].count;
            }
        if (referenced == order.size()) return;
        std::sort(leaves.begin(), leaves.end(),
                  [&](uint32_t a, uint32_t b) { return nodes[a].left_or_first < nodes[b].left_or_first; });
        std::vector<uint32_t> compact;
        compact.reserve(referenced);
        for (uint32_t n : leaves) {
            BuildNode& leaf = nodes[n];
            const uint32_t from = leaf.left_or_first;
            leaf.left_or_first = uint32_t(compact.size());
            compact.insert(compact.end(), order.begin() + from, order.begin() + from + leaf.count);
        }
        order = std::move(compact);
    }
};

// Boxes are padded outward by a few ulps of their largest coordinate, so rounding in the
// device's slab test can never cull a triangle that the exact triangle test would hit. The boxes
// bound the stored corners exactly, so the padding covers position-space rounding only; the
// watertight mode also scales the far slab distances (glsl/common/bvh.glsl, Ize 2013), which
// covers the rounding of t, relative to the distance from the ray origin, at any magnitude.
Vec4 padded(const float* v, float magnitude, float sign, uint32_t w) {
    const float pad = 4.0f * std::numeric_limits<float>::epsilon() * magnitude;
    Vec4 out{v[0] + sign * pad, v[1] + sign * pad, v[2] + sign * pad, 0.0f};
    std::memcpy(&out.w, &w, sizeof w);
    return out;
}
}  // namespace

Bvh build_bvh(const std::vector<ShadowTriangle>& tris, uint32_t first, uint32_t count, const SahMeasure& measure) {
    const auto t0 = std::chrono::steady_clock::now();
    Bvh bvh;
    Builder b;
    b.tris = tris.data() + first;
    b.measure = measure;
    b.tri_box.resize(count);
    b.centroid.resize(count);
    b.order.resize(count);
    for (uint32_t i = 0; i < count; ++i) {
        const ShadowTriangle& t = tris[first + i];
        const float v0[3] = {t.v0.x, t.v0.y, t.v0.z};
        const float v1[3] = {t.v1.x, t.v1.y, t.v1.z};
        const float v2[3] = {t.v2.x, t.v2.y, t.v2.z};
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
    b.bounds(0, count, root.box, root.centroids);
    b.nodes.push_back(root);
    if (count > 0) b.build(count);
    b.drop_unreferenced();
    const auto referenced = uint32_t(b.order.size());

    // Device layout: one BvhNode per interior build node, in build order (siblings adjacent,
    // each subtree contiguous), numbered by a prefix count. A child reference is a node index,
    // or kBvhLeafBit | first triangle for a leaf, whose count sits in max.w. A root that is a
    // leaf still gets a node: traversal always starts at node 0.
    std::vector<uint32_t> device_index(b.nodes.size(), UINT32_MAX);
    uint32_t next = 0;
    for (uint32_t n = 0; n < b.nodes.size(); ++n)
        if (b.nodes[n].count == 0 || n == 0) device_index[n] = next++;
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
            const float origin[3] = {0, 0, 0};
            if (count > 0) {
                child(node, out.left_min, out.left_max, n);
            } else {  // no triangles: both are
                out.left_min = padded(origin, 0, 0, kBvhLeafBit);
                out.left_max = padded(origin, 0, 0, 0);
            }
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
    bvh.order.resize(referenced);
    for (uint32_t i = 0; i < referenced; ++i) bvh.order[i] = first + b.order[i];
    bvh.stats.nodes = next;
    bvh.stats.duplicates = count - referenced;
    bvh.stats.bytes =
        uint64_t(next) * sizeof(BvhNode) + uint64_t(referenced) * (sizeof(ShadowTriangle) + sizeof(uint32_t));
    bvh.stats.build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return bvh;
}

}  // namespace hvk
