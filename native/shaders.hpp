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
Spirv primary_comp_spirv();
Spirv shadow_comp_spirv();
Spirv composite_comp_spirv();
}  // namespace hvk
