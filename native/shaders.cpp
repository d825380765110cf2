#include "shaders.hpp"

#include "composite_comp.h"
#include "primary_comp.h"
#include "primary_fp64_comp.h"
#include "raster_frag.h"
#include "raster_vert.h"
#include "shadow_comp.h"
#include "shadow_fp64_comp.h"

namespace hvk {
Spirv raster_vert_spirv() { return {raster_vert, sizeof raster_vert}; }
Spirv raster_frag_spirv() { return {raster_frag, sizeof raster_frag}; }
Spirv primary_comp_spirv(bool fp64) {
    return fp64 ? Spirv{primary_fp64_comp, sizeof primary_fp64_comp} : Spirv{primary_comp, sizeof primary_comp};
}
Spirv shadow_comp_spirv(bool fp64) {
    return fp64 ? Spirv{shadow_fp64_comp, sizeof shadow_fp64_comp} : Spirv{shadow_comp, sizeof shadow_comp};
}
Spirv composite_comp_spirv() { return {composite_comp, sizeof composite_comp}; }
}  // namespace hvk
