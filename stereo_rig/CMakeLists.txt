# stereo_rig: stations (left + right image + scan), the rig config, and the
# relative motion between stations (3-view P3P via OpenGV, 4-view 3D-3D,
# refined with Ceres). Reads COLMAP data via colmap_ext.
add_library(stereo_rig
  rig_config.cc
  cycle_check.cc
  global_poses.cc
  joint_bundle_adjustment.cc
  triangulation.cc
  relative_motion.cc
  relative_motions.cc
  station_tracks.cc
  stations.cc
)
target_include_directories(stereo_rig PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(stereo_rig
  PUBLIC colmap_ext
  PRIVATE nlohmann_json::nlohmann_json opengv Ceres::ceres
)
