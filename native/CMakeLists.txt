cmake_minimum_required(VERSION 3.18)
project(adaptive_ppm_native LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.9 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)
find_package(embree 3.13 REQUIRED)
find_package(TBB REQUIRED)

# ADAPTIVE_PPM_SANITIZE=ON: AddressSanitizer + UndefinedBehaviorSanitizer build
# (see the README for running the test suite under it).
option(ADAPTIVE_PPM_SANITIZE "Build with ASan and UBSan" OFF)

# NOMINSIZE: nanobind would otherwise compile with -Os, which leaves the vector
# maths out of line and costs the photon loop about half its speed.
nanobind_add_module(_core NB_STATIC NOMINSIZE
  src/bindings/module.cpp
  src/bindings/renderer.cpp
  src/bindings/scene.cpp
  src/bindings/testing.cpp
  src/camera.cpp
  src/camera_pass.cpp
  src/surface_visibility.cpp
  src/data_passes.cpp
  src/denoising_features.cpp
  src/disk_coverage.cpp
  src/final_gather.cpp
  src/direct_light.cpp
  src/embree_scene.cpp
  src/environment_map.cpp
  src/light_sampling.cpp
  src/light_tree.cpp
  src/material.cpp
  src/lights.cpp
  src/photon_allocation.cpp
  src/photon_map.cpp
  src/photon_pass.cpp
  src/progressive_statistics.cpp
  src/error_estimate.cpp
  src/renderer.cpp
  src/record_layout.cpp
  src/scene.cpp
  src/settings.cpp
  src/procedural_textures.cpp
  src/shader_program.cpp
  src/surface_bsdf.cpp
  src/texture.cpp)
target_compile_options(_core PRIVATE -Wall -Wextra)
target_link_libraries(_core PRIVATE embree TBB::tbb)
if(ADAPTIVE_PPM_SANITIZE)
  target_compile_options(_core PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(_core PRIVATE -fsanitize=address,undefined)
endif()

install(TARGETS _core LIBRARY DESTINATION adaptive_ppm_native)
