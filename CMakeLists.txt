cmake_minimum_required(VERSION 3.18)
project(hybridvk LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Vulkan REQUIRED)
find_package(Threads REQUIRED)
find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)

# glsl/*.{vert,frag,comp} -> SPIR-V as C arrays in generated headers, embedded in the library
# (native/shaders.cpp). hvk_shader(VAR SOURCE ENV [DEFINES...]) compiles one variant of a shader for
# the Vulkan target ENV: vulkan1.1 (SPIR-V 1.3, GLSL as the file says), or vulkan1.2 for ray
# queries, which need SPIR-V 1.4 and GLSL 460 (only those variants are compiled as 460).
file(GLOB GLSL_COMMON CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/glsl/common/*.glsl)
set(HVK_CONSTANTS ${CMAKE_SOURCE_DIR}/native/include/hvk_constants.h)
set(SPIRV_HEADERS)
function(hvk_shader var source env)
  set(header ${CMAKE_BINARY_DIR}/spirv/${var}.h)
  set(options)
  if(env STREQUAL "vulkan1.2")
    list(APPEND options --glsl-version 460)
  endif()
  foreach(d ${ARGN})
    list(APPEND options -D${d})
  endforeach()
  add_custom_command(
    OUTPUT ${header}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/spirv
    COMMAND ${GLSLANG_VALIDATOR} -V --target-env ${env} -I${CMAKE_SOURCE_DIR}/glsl/common
            -I${CMAKE_SOURCE_DIR}/native/include ${options} --vn ${var} -o ${header} ${CMAKE_SOURCE_DIR}/glsl/${source}
    DEPENDS ${CMAKE_SOURCE_DIR}/glsl/${source} ${GLSL_COMMON} ${HVK_CONSTANTS}
    COMMENT "glslangValidator ${source} ${options}"
    VERBATIM)
  set(SPIRV_HEADERS ${SPIRV_HEADERS} ${header} PARENT_SCOPE)
endfunction()

hvk_shader(raster_vert raster.vert vulkan1.1)
hvk_shader(raster_frag raster.frag vulkan1.1)
hvk_shader(composite_comp composite.comp vulkan1.1)
hvk_shader(composite_denoised_comp composite.comp vulkan1.1 HVK_DENOISED)
hvk_shader(denoise_aaf_comp denoise_aaf.comp vulkan1.1)
hvk_shader(denoise_atrous_comp denoise_atrous.comp vulkan1.1)
hvk_shader(loop_probe_comp loop_probe.comp vulkan1.1)
hvk_shader(map_vert map.vert vulkan1.1)
hvk_shader(map_frag map.frag vulkan1.1)
# The shadow map's lookup: one variant per technique (HVK_SHADOWS_* value), each declaring only the
# samplers it reads.
hvk_shader(shadow_map_hard_comp shadow_map.comp vulkan1.1 HVK_VARIANT_SHADOWS=1)
hvk_shader(shadow_map_pcf_comp shadow_map.comp vulkan1.1 HVK_VARIANT_SHADOWS=2)
hvk_shader(shadow_map_pcss_comp shadow_map.comp vulkan1.1 HVK_VARIANT_SHADOWS=3)
# The ray passes: one variant per accel mode (HVK_ACCEL_* value: the traversal it compiles, and so
# the buffers it binds), each again with HVK_FP64, the watertight test's double-precision
# tie-break for devices with shaderFloat64 (a module that declares Float64 may only run where it
# is enabled).
set(HVK_ACCELS none spheres bvh rayquery grid)  # in HVK_ACCEL_* order
# The shadow pass again with HVK_SHADOW_AUX, the outputs a denoiser reads (only its frames run it).
foreach(pass primary shadow)
  set(value 0)
  foreach(accel ${HVK_ACCELS})
    set(env vulkan1.1)
    if(accel STREQUAL "rayquery")
      set(env vulkan1.2)
    endif()
    hvk_shader(${pass}_${accel}_comp ${pass}.comp ${env} HVK_VARIANT_ACCEL=${value})
    hvk_shader(${pass}_${accel}_fp64_comp ${pass}.comp ${env} HVK_VARIANT_ACCEL=${value} HVK_FP64)
    if(pass STREQUAL shadow)
      hvk_shader(${pass}_${accel}_aux_comp ${pass}.comp ${env} HVK_VARIANT_ACCEL=${value} HVK_SHADOW_AUX)
      hvk_shader(${pass}_${accel}_fp64_aux_comp ${pass}.comp ${env} HVK_VARIANT_ACCEL=${value} HVK_FP64 HVK_SHADOW_AUX)
    endif()
    math(EXPR value "${value} + 1")
  endforeach()
endforeach()

option(HVK_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

add_library(hybridvk SHARED
  native/accel_structure.cpp native/api.cpp native/binding_table.cpp native/buffers.cpp native/bvh.cpp native/bvh_cache.cpp native/bvh_thread.cpp
  native/backfaces.cpp native/camera.cpp native/check.cpp native/config.cpp native/context.cpp native/enclosure.cpp
  native/grid.cpp native/light_backfaces.cpp native/receiver_faces.cpp
  native/frame.cpp native/loop_probe.cpp native/pass.cpp native/pass_composite.cpp native/pass_denoise.cpp
  native/pass_primary.cpp
  native/pass_map.cpp native/pass_map_lookup.cpp native/pass_raster.cpp native/pass_shadow.cpp native/pipelines.cpp
  native/occlusion.cpp native/raster_geometry.cpp native/renderer.cpp native/scene.cpp native/shaders.cpp native/shadow_map.cpp ${SPIRV_HEADERS})
target_include_directories(hybridvk PRIVATE native native/include ${CMAKE_BINARY_DIR}/spirv)
target_link_libraries(hybridvk PRIVATE Vulkan::Vulkan Threads::Threads)
target_compile_options(hybridvk PRIVATE -Wall -Wextra -Wpedantic -Wno-missing-field-initializers)
set_target_properties(hybridvk PROPERTIES CXX_VISIBILITY_PRESET hidden)
target_compile_definitions(hybridvk PRIVATE HVK_BUILD)
if(HVK_SANITIZE)
  # UBSan halts on the first error (no recovery); `make sanitize` builds this into build-asan and
  # runs the create/render/destroy driver below and a selection of the Python tests.
  set(HVK_SANITIZE_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_compile_options(hybridvk PRIVATE ${HVK_SANITIZE_FLAGS})
  target_link_options(hybridvk PRIVATE ${HVK_SANITIZE_FLAGS})
  add_executable(hvk_cycles tests/native/cycles.cpp)
  target_include_directories(hvk_cycles PRIVATE native/include)
  target_compile_options(hvk_cycles PRIVATE -Wall -Wextra -Wpedantic ${HVK_SANITIZE_FLAGS})
  target_link_options(hvk_cycles PRIVATE ${HVK_SANITIZE_FLAGS})
  target_link_libraries(hvk_cycles PRIVATE hybridvk)
  add_library(hvk_keep_loaded SHARED tests/native/keep_loaded.cpp)
endif()

# Beside the library in the build folder too, for a library used from there (HYBRIDVK_LIB).
configure_file(native/include/hvk_constants.h ${CMAKE_BINARY_DIR}/hvk_constants.h COPYONLY)

if(SKBUILD)
  install(TARGETS hybridvk LIBRARY DESTINATION hybrid_vk)
  # The shared constants, read by hybrid_vk/constants.py.
  install(FILES native/include/hvk_constants.h DESTINATION hybrid_vk)
endif()
