// --accel grid: a uniform grid over the objects' bounding spheres, walked cell by cell by a 3-D
// DDA (Amanatides & Woo 1987). The room's boxes sit one to a cell of a regular lattice, so a
// shadow ray passes a handful of cells where the BVH makes it test ~30 boxes (docs/results.md, "A
// uniform grid in place of the tree"). Built in O(objects) at each configuration that needs it.
//
// Resolution: about one cell per object, the density Ize, Shirley & Parker 2007 ("Grid creation
// strategies for efficient ray tracing", sec. 3) find best for uniform grids, as cells of cube
// shape; each axis at most 4 cbrt(objects) + 1 cells, so a flat scene cannot explode the count.
// Layout: compact, each cell a run of references (Lagae & Dutre 2008, "Compact, fast and robust
// grids for ray tracing"), here copies of Object records so a reference costs one fetch.
// The enclosure (object 0, when the scene declares one) stays outside the grid, as it stays
// outside the BVH: its few large faces would be listed in every border cell.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "buffers.hpp"
#include "context.hpp"
#include "layouts.hpp"

namespace hvk {
struct SceneBuffers;

// What a grid is built for: the light-backface skip (light_backfaces.hpp) lists each object's
// light-facing triangles alone, and those depend on the light.
struct GridRecipe {
    bool light_backfaces = false;
    std::array<float, 4> light{};  // centre, radius (light_backfaces only)
    bool operator==(const GridRecipe& o) const { return light_backfaces == o.light_backfaces && light == o.light; }
};

// Where the grid lies, as the walk reads it from the frame's parameters (frame.glsl grid_lo,
// grid_cell, grid_dims): the same for every ray, so a uniform read, not a texel fetch a ray.
struct GridFrame {
    Vec4 lo{};         // lower corner (float32, as the cells were registered against it)
    Vec4 cell_size{};  // xyz
    UVec4 dims{};      // cells along x, y, z; w: 1 where no two objects' spheres are equal (the receiver skip)
};

struct GridStats {
    uint32_t cells = 0;
    uint32_t references = 0;       // object entries over all cells
    uint32_t light_backfaces = 0;  // faces the light-backface skip leaves out of the references' runs
    double build_ms = 0;
    uint64_t bytes = 0;  // records, triangles and ids on the device
};

// The grid on the host. Records, as RGBA32F texels two a record (glsl/common/accel_grid.glsl):
//   [0, cells) one per cell, x fastest: range.x = its first reference record, range.y = count
//   then the references: Object records, range.x = first triangle (grid order), range.y = count
// and the cells' placement (GridFrame), which the frame's parameters carry.
// An object is listed in every cell its sphere's bounding box meets, grown by 1e-3 of a cell so a
// DDA step rounded across a cell face still finds it.
// triangles: the enclosure's first, then each object's in place with the ones its references run
// over first (all of them without the skip); ids: grid order -> scene triangle.
struct HostGrid {
    std::vector<Object> records;
    std::vector<ShadowTriangle> triangles;
    std::vector<uint32_t> ids;
    GridFrame frame;
    GridStats stats;
};
HostGrid build_grid(const std::vector<ShadowTriangle>& triangles, const std::vector<Object>& objects,
                    uint32_t enclosure_triangles, const GridRecipe& recipe);

struct GridBuffers {
    Buffer records, triangles, ids;
    UniqueBufferView record_texels, triangle_texels;
    bool record_texels_whole = false, triangle_texels_whole = false;
    GridFrame frame;
    GridStats stats;
    GridRecipe recipe;
};

// Builds and uploads the scene's grid for `recipe`, unless it is built for that recipe already.
void ensure_grid(const Context& ctx, SceneBuffers& scene, const GridRecipe& recipe);

}  // namespace hvk
