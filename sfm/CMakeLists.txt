# sfm: the pipeline's stages and the controller that runs them (the paper's
# Fig. 2): relative motions of all station pairs, their validation (grid,
# image and cycle checks, written back into the database), global poses,
# triangulation, the joint bundle adjustment and its rounds, and the
# subcommands of colmap_lidar_mapper as functions.
add_library(sfm
  cycle_check.cc
  global_poses.cc
  image_consistency.cc
  joint_bundle_adjustment.cc
  joint_refinement.cc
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
