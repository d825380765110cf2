#include "shaders.hpp"

#include <algorithm>

#include "check.hpp"
#include "composite_comp.h"
#include "composite_denoised_comp.h"
#include "denoise_aaf_comp.h"
#include "denoise_atrous_comp.h"
#include "loop_probe_comp.h"
#include "map_frag.h"
#include "map_vert.h"
#include "primary_bvh_comp.h"
#include "primary_bvh_fp64_comp.h"
#include "primary_grid_comp.h"
#include "primary_grid_fp64_comp.h"
#include "primary_none_comp.h"
#include "primary_none_fp64_comp.h"
#include "primary_rayquery_comp.h"
#include "primary_rayquery_fp64_comp.h"
#include "primary_spheres_comp.h"
#include "primary_spheres_fp64_comp.h"
#include "raster_frag.h"
#include "raster_vert.h"
#include "shadow_bvh_aux_comp.h"
#include "shadow_bvh_comp.h"
#include "shadow_bvh_fp64_aux_comp.h"
#include "shadow_bvh_fp64_comp.h"
#include "shadow_grid_aux_comp.h"
#include "shadow_grid_comp.h"
#include "shadow_grid_fp64_aux_comp.h"
#include "shadow_grid_fp64_comp.h"
#include "shadow_map_hard_comp.h"
#include "shadow_map_pcf_comp.h"
#include "shadow_map_pcss_comp.h"
#include "shadow_none_aux_comp.h"
#include "shadow_none_comp.h"
#include "shadow_none_fp64_aux_comp.h"
#include "shadow_none_fp64_comp.h"
#include "shadow_rayquery_aux_comp.h"
#include "shadow_rayquery_comp.h"
#include "shadow_rayquery_fp64_aux_comp.h"
#include "shadow_rayquery_fp64_comp.h"
#include "shadow_spheres_aux_comp.h"
#include "shadow_spheres_comp.h"
#include "shadow_spheres_fp64_aux_comp.h"
#include "shadow_spheres_fp64_comp.h"

namespace hvk {

namespace {
template <size_t N>
Spirv of(const uint32_t (&words)[N]) {
    return {words, sizeof words};
}

// [accel][fp64], accel in HVK_ACCEL_* order.
const Spirv kPrimary[HVK_ACCEL_COUNT][2] = {{of(primary_none_comp), of(primary_none_fp64_comp)},
                                            {of(primary_spheres_comp), of(primary_spheres_fp64_comp)},
                                            {of(primary_bvh_comp), of(primary_bvh_fp64_comp)},
                                            {of(primary_rayquery_comp), of(primary_rayquery_fp64_comp)},
                                            {of(primary_grid_comp), of(primary_grid_fp64_comp)}};
const Spirv kShadow[HVK_ACCEL_COUNT][2] = {{of(shadow_none_comp), of(shadow_none_fp64_comp)},
                                           {of(shadow_spheres_comp), of(shadow_spheres_fp64_comp)},
                                           {of(shadow_bvh_comp), of(shadow_bvh_fp64_comp)},
                                           {of(shadow_rayquery_comp), of(shadow_rayquery_fp64_comp)},
                                           {of(shadow_grid_comp), of(shadow_grid_fp64_comp)}};
const Spirv kShadowAux[HVK_ACCEL_COUNT][2] = {{of(shadow_none_aux_comp), of(shadow_none_fp64_aux_comp)},
                                              {of(shadow_spheres_aux_comp), of(shadow_spheres_fp64_aux_comp)},
                                              {of(shadow_bvh_aux_comp), of(shadow_bvh_fp64_aux_comp)},
                                              {of(shadow_rayquery_aux_comp), of(shadow_rayquery_fp64_aux_comp)},
                                              {of(shadow_grid_aux_comp), of(shadow_grid_fp64_aux_comp)}};
}  // namespace

Spirv spirv(Shader shader, uint32_t accel, bool fp64) {
    if (accel >= HVK_ACCEL_COUNT)
        fail(HVK_ERROR_INVALID_ARGUMENT, "no shader variant for accel " + std::to_string(accel));
    switch (shader) {
        case Shader::RasterVert: return of(raster_vert);
        case Shader::RasterFrag: return of(raster_frag);
        case Shader::Primary: return kPrimary[accel][fp64 ? 1 : 0];
        case Shader::Shadow: return kShadow[accel][fp64 ? 1 : 0];
        case Shader::ShadowAux: return kShadowAux[accel][fp64 ? 1 : 0];
        case Shader::Composite: return of(composite_comp);
        case Shader::CompositeDenoised: return of(composite_denoised_comp);
        case Shader::DenoiseAaf: return of(denoise_aaf_comp);
        case Shader::DenoiseAtrous: return of(denoise_atrous_comp);
        case Shader::LoopProbe: return of(loop_probe_comp);
        case Shader::MapVert: return of(map_vert);
        case Shader::MapFrag: return of(map_frag);
        case Shader::ShadowMapHard: return of(shadow_map_hard_comp);
        case Shader::ShadowMapPcf: return of(shadow_map_pcf_comp);
        case Shader::ShadowMapPcss: return of(shadow_map_pcss_comp);
    }
    fail(HVK_ERROR_INVALID_ARGUMENT, "unknown shader");
}

std::vector<uint32_t> declared_bindings(Spirv code) {
    // SPIR-V: a 5-word header, then instructions whose first word is (word count << 16) | opcode.
    constexpr uint32_t kOpDecorate = 71, kDecorationBinding = 33, kDecorationDescriptorSet = 34;
    const size_t n = code.bytes / sizeof(uint32_t);
    std::vector<uint32_t> bindings;
    for (size_t i = 5; i < n;) {
        const uint32_t count = code.words[i] >> 16, opcode = code.words[i] & 0xffffu;
        if (count == 0 || i + count > n) fail(HVK_ERROR_VULKAN, "malformed embedded SPIR-V");
        if (opcode == kOpDecorate && count >= 4 && code.words[i + 2] == kDecorationBinding)
            bindings.push_back(code.words[i + 3]);
        if (opcode == kOpDecorate && count >= 4 && code.words[i + 2] == kDecorationDescriptorSet &&
            code.words[i + 3] != 0)
            fail(HVK_ERROR_VULKAN, "embedded SPIR-V uses a descriptor set other than 0");
        i += count;
    }
    std::sort(bindings.begin(), bindings.end());
    bindings.erase(std::unique(bindings.begin(), bindings.end()), bindings.end());
    return bindings;
}

}  // namespace hvk
