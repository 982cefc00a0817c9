# stereo_rig: stations (left + right image + scan), their keypoint tracks and
# the two-station geometry (3-view P3P via OpenGV, 4-view 3D-3D, refined on
# reprojection error with Ceres). Reads COLMAP data through colmap_ext.
add_library(stereo_rig
  relative_motion.cc
  station_tracks.cc
  stations.cc
)
target_include_directories(stereo_rig PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(stereo_rig
  PUBLIC colmap_ext
  PRIVATE opengv Ceres::ceres
)
