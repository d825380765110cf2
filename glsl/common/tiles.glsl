#ifndef HVK_TILES_GLSL
#define HVK_TILES_GLSL
// Which tile of the image a workgroup shades, in a strided order. lavapipe hands each of its N
// compute threads one contiguous run of a dispatch's workgroups, num_iters / N of them in the
// order x fastest (llvmpipe lp_cs_tpool.c, lp_cs_tpool_queue_task: iter_per_thread), so in row
// order each thread takes a band of the image, and where a band holds more work (the floor under
// the boxes) one thread still works long after the other is done. So the tiles, in row order, are
// cut into runs of HVK_TILE_RUN, the runs into strips of M runs each (HVK_TILE_STRIP_RUNS, fewer on
// a small image), and the host dispatches strips * HVK_TILE_RUN x M workgroups (native/pass.hpp
// dispatch_strided_tiles): workgroup (x, b) shades tile x % HVK_TILE_RUN of run b of strip
// x / HVK_TILE_RUN. A contiguous run of workgroups (b from b0 to b1, every x) then takes the same
// part of every strip, for up to M threads, and one thread's workgroups follow each other along
// runs of neighbouring tiles, whose image rows the CPU's prefetchers stream (single tiles strided
// from strip to strip each read 64 image rows cold: the step-1 shadow pass took 1.2-1.3x as long,
// docs/decisions.md). Which tile a workgroup shades changes no pixel's answer.
#include "frame.glsl"

// The first pixel of this workgroup's tile, whose invocations shade `footprint` pixels of the
// image: false for a workgroup past the last tile (the dispatch rounds up to whole strips).
bool strided_tile(uvec2 footprint, out uvec2 first) {
    uvec2 tiles = (frame.dims.xy + footprint - 1u) / footprint;
    uint run = (gl_WorkGroupID.x / HVK_TILE_RUN) * gl_NumWorkGroups.y + gl_WorkGroupID.y;
    uint t = run * HVK_TILE_RUN + gl_WorkGroupID.x % HVK_TILE_RUN;
    first = uvec2(t % tiles.x, t / tiles.x) * footprint;
    return t < tiles.x * tiles.y;
}
#endif
