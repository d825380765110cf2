#include "shaders.hpp"

#include "composite_comp.h"
#include "primary_comp.h"
#include "raster_frag.h"
#include "raster_vert.h"
#include "shadow_comp.h"

namespace hvk {
Spirv raster_vert_spirv() { return {raster_vert, sizeof raster_vert}; }
Spirv raster_frag_spirv() { return {raster_frag, sizeof raster_frag}; }
Spirv primary_comp_spirv() { return {primary_comp, sizeof primary_comp}; }
Spirv shadow_comp_spirv() { return {shadow_comp, sizeof shadow_comp}; }
Spirv composite_comp_spirv() { return {composite_comp, sizeof composite_comp}; }
}  // namespace hvk
