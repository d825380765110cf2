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

# glsl/*.{vert,frag,comp} -> SPIR-V as C arrays in generated headers, embedded in the library.
set(SHADERS raster.vert raster.frag primary.comp shadow.comp composite.comp)
file(GLOB GLSL_COMMON CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/glsl/common/*.glsl)
set(SPIRV_HEADERS)
foreach(shader ${SHADERS})
  string(REPLACE "." "_" var ${shader})
  set(header ${CMAKE_BINARY_DIR}/spirv/${var}.h)
  add_custom_command(
    OUTPUT ${header}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/spirv
    COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.1 -I${CMAKE_SOURCE_DIR}/glsl/common
            --vn ${var} -o ${header} ${CMAKE_SOURCE_DIR}/glsl/${shader}
    DEPENDS ${CMAKE_SOURCE_DIR}/glsl/${shader} ${GLSL_COMMON}
    COMMENT "glslangValidator ${shader}"
    VERBATIM)
  list(APPEND SPIRV_HEADERS ${header})
endforeach()
# The ray passes again with HVK_FP64: the watertight test's double-precision tie-break, for
# devices with shaderFloat64 (a module that declares Float64 may only run where it is enabled).
foreach(shader primary shadow)
  set(header ${CMAKE_BINARY_DIR}/spirv/${shader}_fp64_comp.h)
  add_custom_command(
    OUTPUT ${header}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/spirv
    COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.1 -I${CMAKE_SOURCE_DIR}/glsl/common -DHVK_FP64
            --vn ${shader}_fp64_comp -o ${header} ${CMAKE_SOURCE_DIR}/glsl/${shader}.comp
    DEPENDS ${CMAKE_SOURCE_DIR}/glsl/${shader}.comp ${GLSL_COMMON}
    COMMENT "glslangValidator ${shader}.comp -DHVK_FP64"
    VERBATIM)
  list(APPEND SPIRV_HEADERS ${header})
endforeach()

option(HVK_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

add_library(hybridvk SHARED
  native/api.cpp native/buffers.cpp native/bvh.cpp native/check.cpp native/context.cpp
  native/passes.cpp native/pipelines.cpp native/shaders.cpp ${SPIRV_HEADERS})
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

if(SKBUILD)
  install(TARGETS hybridvk LIBRARY DESTINATION hybrid_vk)
endif()
