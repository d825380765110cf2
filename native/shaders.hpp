// SPIR-V compiled from glsl/ by glslangValidator at build time and embedded in the library.
#pragma once
#include <cstddef>
#include <cstdint>

namespace hvk {
struct Spirv {
    const uint32_t* words;
    size_t bytes;
};
Spirv raster_vert_spirv();
Spirv raster_frag_spirv();
// fp64: the variant built with HVK_FP64 (needs shaderFloat64 enabled on the device).
Spirv primary_comp_spirv(bool fp64);
Spirv shadow_comp_spirv(bool fp64);
Spirv composite_comp_spirv();
}  // namespace hvk
