#include "grid.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>

#include "light_backfaces.hpp"
#include "scene.hpp"

namespace hvk {

namespace {
constexpr double kCellsPerObject = 1.0;  // Ize, Shirley & Parker 2007: lambda near 1 (see grid.hpp)
constexpr double kRegisterSlack = 1e-3;  // of a cell: how far a rounded DDA step may stray
constexpr double kBoundsPad = 1e-4;      // of the grid's extent, so no sphere touches its faces

double sphere_coord(const Object& o, int a) { return a == 0 ? o.sphere.x : a == 1 ? o.sphere.y : o.sphere.z; }

// Whether no two objects (the enclosure too) have spheres the shader's vec4 == finds equal, so a
// sphere names its object (the receiver skip, accel_grid.glsl). Compared as floats, with -0 as 0
// and denormals flushed to 0, as a device that flushes them would see them.
float comparable(float v) { return std::fabs(v) < std::numeric_limits<float>::min() ? 0.0f : v; }
bool spheres_distinct(const std::vector<Object>& objects) {
    std::vector<std::array<float, 4>> keys(objects.size());
    for (size_t k = 0; k < objects.size(); ++k) {
        const Vec4& s = objects[k].sphere;
        keys[k] = {comparable(s.x), comparable(s.y), comparable(s.z), comparable(s.w)};
    }
    std::sort(keys.begin(), keys.end());
    return std::adjacent_find(keys.begin(), keys.end()) == keys.end();
}
}  // namespace

HostGrid build_grid(const std::vector<ShadowTriangle>& triangles, const std::vector<Object>& objects,
                    uint32_t enclosure_triangles, const GridRecipe& recipe) {
    const auto t0 = std::chrono::steady_clock::now();
    HostGrid g;
    const size_t first_object = enclosure_triangles > 0 ? 1 : 0;  // the enclosure is object 0
    const size_t listed = objects.size() - first_object;

    // Triangles: each object's run with the faces its references cover first.
    g.triangles = triangles;
    g.ids.resize(triangles.size());
    for (uint32_t i = 0; i < g.ids.size(); ++i) g.ids[i] = i;
    std::vector<uint32_t> covered(objects.size(), 0);
    for (size_t k = first_object; k < objects.size(); ++k) {
        const uint32_t first = objects[k].range.x, count = objects[k].range.y;
        covered[k] = count;
        if (!recipe.light_backfaces) continue;
        const std::vector<uint32_t> kept = light_facing_triangles(triangles, first, count, recipe.light);
        std::vector<char> is_kept(count, 0);
        uint32_t at = first;
        for (uint32_t i : kept) {
            is_kept[i - first] = 1;
            g.ids[at++] = i;
        }
        for (uint32_t i = 0; i < count; ++i)
            if (!is_kept[i]) g.ids[at++] = first + i;
        for (uint32_t i = first; i < first + count; ++i) g.triangles[i] = triangles[g.ids[i]];
        covered[k] = uint32_t(kept.size());
        g.stats.light_backfaces += count - covered[k];
    }

    // Bounds: every listed sphere, padded.
    std::array<double, 3> lo{0, 0, 0}, hi{1, 1, 1};
    if (listed > 0) {
        lo = {HUGE_VAL, HUGE_VAL, HUGE_VAL};
        hi = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL};
        for (size_t k = first_object; k < objects.size(); ++k)
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], sphere_coord(objects[k], a) - objects[k].sphere.w);
                hi[a] = std::max(hi[a], sphere_coord(objects[k], a) + objects[k].sphere.w);
            }
    }
    double largest = 0, scale = 1;
    for (int a = 0; a < 3; ++a) {
        largest = std::max(largest, hi[a] - lo[a]);
        scale = std::max({scale, std::fabs(lo[a]), std::fabs(hi[a])});
    }
    const double pad = kBoundsPad * largest + 1e-6 * scale;
    std::array<double, 3> size{};
    double volume = 1;
    for (int a = 0; a < 3; ++a) {
        lo[a] -= pad;
        hi[a] += pad;
        size[a] = hi[a] - lo[a];
        volume *= size[a];
    }
    // Cube-shaped cells, about kCellsPerObject per object; an axis capped at 4 cbrt(objects) + 1.
    const double cell = std::cbrt(volume / (kCellsPerObject * double(std::max<size_t>(listed, 1))));
    const uint32_t axis_cap = uint32_t(4.0 * std::cbrt(double(std::max<size_t>(listed, 1)))) + 1;
    std::array<double, 3> cs{};
    std::array<uint32_t, 3> dims{};
    for (int a = 0; a < 3; ++a) {
        const double n = std::ceil(size[a] / cell);
        dims[a] = listed == 0 ? 1u : uint32_t(std::clamp(n, 1.0, double(axis_cap)));
        cs[a] = size[a] / dims[a];
    }
    // Float32 corner and cell size, as the shader reads them, and the cells from those.
    const Vec4 lo_f{float(lo[0]), float(lo[1]), float(lo[2]), 0};
    const Vec4 cs_f{float(cs[0]), float(cs[1]), float(cs[2]), 0};
    const std::array<double, 3> lo_d{lo_f.x, lo_f.y, lo_f.z}, cs_d{cs_f.x, cs_f.y, cs_f.z};
    const size_t cells = size_t(dims[0]) * dims[1] * dims[2];
    std::vector<uint32_t> per_cell(cells + 1, 0);
    auto cell_span = [&](const Object& o, int a, int& c0, int& c1) {
        const double slack = kRegisterSlack * cs_d[a];
        const double c = sphere_coord(o, a), r = o.sphere.w;
        c0 = int(std::clamp(std::floor((c - r - slack - lo_d[a]) / cs_d[a]), 0.0, double(dims[a] - 1)));
        c1 = int(std::clamp(std::floor((c + r + slack - lo_d[a]) / cs_d[a]), 0.0, double(dims[a] - 1)));
    };
    auto for_cells = [&](const Object& o, auto&& visit) {
        std::array<int, 3> c0{}, c1{};
        for (int a = 0; a < 3; ++a) cell_span(o, a, c0[a], c1[a]);
        for (int z = c0[2]; z <= c1[2]; ++z)
            for (int y = c0[1]; y <= c1[1]; ++y)
                for (int x = c0[0]; x <= c1[0]; ++x) visit(size_t(x) + dims[0] * (size_t(y) + size_t(dims[1]) * z));
    };
    // Counting sort of the references by cell (Lagae & Dutre 2008): count, prefix sum, fill.
    for (size_t k = first_object; k < objects.size(); ++k) for_cells(objects[k], [&](size_t c) { ++per_cell[c + 1]; });
    for (size_t c = 0; c < cells; ++c) per_cell[c + 1] += per_cell[c];
    const size_t references = per_cell[cells];
    const uint32_t reference_base = uint32_t(cells);
    g.records.resize(reference_base + references);
    g.frame = {lo_f, cs_f, {dims[0], dims[1], dims[2], spheres_distinct(objects) ? 1u : 0u}};
    for (size_t c = 0; c < cells; ++c)
        g.records[c] = {{0, 0, 0, 0}, {reference_base + per_cell[c], per_cell[c + 1] - per_cell[c], 0, 0}};
    std::vector<uint32_t> fill(per_cell.begin(), per_cell.end() - 1);
    for (size_t k = first_object; k < objects.size(); ++k)
        for_cells(objects[k], [&](size_t c) {
            Object r = objects[k];
            r.range.y = covered[k];
            g.records[reference_base + fill[c]++] = r;
        });
    g.stats.cells = uint32_t(cells);
    g.stats.references = uint32_t(references);
    g.stats.build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return g;
}

void ensure_grid(const Context& ctx, SceneBuffers& s, const GridRecipe& recipe) {
    if (s.grid && s.grid->recipe == recipe) return;
    s.grid.reset();  // built for another recipe (or light): none bound until the new one is up
    HostGrid host = build_grid(s.host_triangles, s.host_objects, s.enclosure_triangles, recipe);
    auto b = std::make_unique<GridBuffers>();
    const VkBufferUsageFlags texel_usage =
        VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT;
    b->records = make_uploaded_buffer(ctx, host.records.data(), host.records.size() * sizeof(Object), texel_usage);
    b->record_texels = make_texel_view(ctx, b->records);
    b->record_texels_whole = texel_view_whole(ctx, b->records);
    b->triangles =
        make_uploaded_buffer(ctx, host.triangles.data(), host.triangles.size() * sizeof(ShadowTriangle), texel_usage);
    b->triangle_texels = make_texel_view(ctx, b->triangles);
    b->triangle_texels_whole = texel_view_whole(ctx, b->triangles);
    b->ids = make_uploaded_buffer(ctx, host.ids.data(), host.ids.size() * sizeof(uint32_t),
                                  VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    b->frame = host.frame;
    b->stats = host.stats;
    b->stats.bytes = host.records.size() * sizeof(Object) + host.triangles.size() * sizeof(ShadowTriangle) +
                     host.ids.size() * sizeof(uint32_t);
    b->recipe = recipe;
    s.grid = std::move(b);
}

}  // namespace hvk
