#ifndef HVK_TILES_GLSL
#define HVK_TILES_GLSL
// Which tile of the image a workgroup shades, in a strided order. lavapipe hands each of its N
// compute threads one contiguous run of a dispatch's workgroups, num_iters / N of them in the
// order x fastest (llvmpipe lp_cs_tpool.c, lp_cs_tpool_queue_task: iter_per_thread), so in row
// order each thread takes a band of the image, and where a band holds more work (the floor under
// the boxes) one thread still works long after the other is done. So the host dispatches
// HVK_TILE_STRIPS x M workgroups (native/pass.hpp strided_dispatch), M = ceil(tiles / strips), and
// workgroup (a, b) shades tile a * M + b in row order: the image cut into HVK_TILE_STRIPS strips of
// M tiles, and a contiguous run of workgroups (b from b0 to b1, every a) takes the same part of
// every strip. Which tile a workgroup shades changes no pixel's answer.
#include "frame.glsl"

// The tile of this workgroup, whose invocations shade `footprint` pixels of the image: false for
// a workgroup past the last tile (the dispatch rounds up to whole strips).
bool strided_tile(uvec2 footprint, out uvec2 tile) {
    uvec2 tiles = (frame.dims.xy + footprint - 1u) / footprint;
    uint t = gl_WorkGroupID.x * gl_NumWorkGroups.y + gl_WorkGroupID.y;
    tile = uvec2(t % tiles.x, t / tiles.x);
    return t < tiles.x * tiles.y;
}
#endif
