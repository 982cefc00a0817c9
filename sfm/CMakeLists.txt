# sfm: the pipeline's stages and the controller that runs them (the paper's
# Fig. 2): relative motions of all station pairs, their validation (grid,
# image and cycle checks, written back into the database), global poses,
# triangulation, the joint bundle adjustment and its rounds, and the
# subcommands of colmap_lidar_mapper as functions.
add_library(sfm
  cloud_colors.cc
  cycle_check.cc
  descriptor_cosines.cc
  global_poses.cc
  image_consistency.cc
  joint_bundle_adjustment.cc
  joint_refinement.cc
  lidar_backbone.cc
  lidar_mapper.cc
  mapper_commands.cc
  pair_selection.cc
  pair_validation.cc
  relative_motions.cc
  triangulation.cc
)
target_include_directories(sfm PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(sfm
  PUBLIC stereo_rig lidar colmap_ext base nlohmann_json::nlohmann_json
  PRIVATE Ceres::ceres
)

# The image check's descriptor product, compiled for AVX2 and FMA where the
# compiler can (used where the processor can; sfm/descriptor_cosines.h).
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag("-mavx2 -mfma" COLMAP_LIDAR_COMPILER_HAS_AVX2)
if(COLMAP_LIDAR_COMPILER_HAS_AVX2)
  target_sources(sfm PRIVATE descriptor_cosines_avx2.cc)
  set_source_files_properties(descriptor_cosines_avx2.cc PROPERTIES
    COMPILE_OPTIONS "-mavx2;-mfma" COMPILE_DEFINITIONS "EIGEN_MAX_ALIGN_BYTES=16")
  set_source_files_properties(descriptor_cosines.cc PROPERTIES
    COMPILE_DEFINITIONS "COLMAP_LIDAR_HAVE_AVX2_COSINES")
endif()
