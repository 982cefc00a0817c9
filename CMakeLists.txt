cmake_minimum_required(VERSION 3.18)
project(colmap_lidar VERSION 0.1.0 LANGUAGES CXX)

# Release by default: anything timed must be an optimised build.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(COLMAP_LIDAR_BUILD_TESTS "Build the GoogleTest tests" ON)
# AddressSanitizer + UndefinedBehaviorSanitizer over everything
# (scripts/run_tests.sh --sanitize): any report fails the test that made it.
option(COLMAP_LIDAR_SANITIZE "Build with ASan and UBSan" OFF)
# libFuzzer targets (tests/fuzz) with ASan and UBSan; needs clang
# (scripts/fuzz.sh configures it).
option(COLMAP_LIDAR_FUZZ "Build the fuzz targets with libFuzzer (clang)" OFF)

# --- Dependencies (all from Debian packages, see scripts/install_deps.sh) ---
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Ceres 2.1 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 2 REQUIRED)
find_package(Threads REQUIRED)
find_package(octomap REQUIRED)
find_package(opengv REQUIRED)
find_package(Flann QUIET CONFIG)
# PCL on Debian 12 pulls in VTK, whose CMake config fails ("VTK::mpi ...
# MPI::MPI_C not found"). We need no VTK.
set(CMAKE_DISABLE_FIND_PACKAGE_VTK TRUE)
find_package(PCL 1.12 REQUIRED COMPONENTS common io kdtree search registration)
# FLANN's header-only KD-tree (lidar/scan_planes.cc) refers to lz4 (its
# serialisation), which PCL's libraries link but do not pass on.
find_library(LZ4_LIBRARY NAMES lz4 REQUIRED)
find_path(STB_INCLUDE_DIR stb_image_write.h PATH_SUFFIXES stb REQUIRED)

# The `colmap` program is found at run time (tests skip where it is absent);
# its path is baked in as the default the tests use.
find_program(COLMAP_EXECUTABLE colmap)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
if(COLMAP_LIDAR_SANITIZE OR COLMAP_LIDAR_FUZZ)
  set(sanitizers -fsanitize=address,undefined -fno-sanitize-recover=undefined
                 -fno-omit-frame-pointer)
  add_compile_options(${sanitizers} -g)
  add_link_options(${sanitizers})
endif()
if(COLMAP_LIDAR_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "COLMAP_LIDAR_FUZZ needs clang (CMAKE_CXX_COMPILER=clang++)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# One library per folder; each may use only the layers below it:
#   base <- colmap_ext <- stereo_rig <- sfm <- eval <- tools
#   base <- lidar <- sfm;  colmap_ext, lidar <- datasets <- tools
# checked on every build: a library that includes a header of a layer it may
# not use fails it (scripts/check_layers.sh has the table,
# docs/ARCHITECTURE.md draws it).
add_custom_target(check_layers ALL
  COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check_layers.sh ${PROJECT_SOURCE_DIR}
  COMMENT "Checking the layers' #include lines (scripts/check_layers.sh)"
  VERBATIM)

add_subdirectory(base)
add_subdirectory(colmap_ext)
add_subdirectory(lidar)
add_subdirectory(stereo_rig)
add_subdirectory(sfm)
add_subdirectory(eval)
add_subdirectory(datasets)
add_subdirectory(report)
add_subdirectory(tools)

if(COLMAP_LIDAR_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
