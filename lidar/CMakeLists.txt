# lidar: scans, occupancy grids and LiDAR residuals. Plain Eigen containers;
# no COLMAP formats (PCL and OctoMap will stay behind adapters in here).
add_library(lidar
  occupancy_grid.cc
  octomap_grid.cc
  point_cloud.cc
  scan_io.cc
)
target_include_directories(lidar PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lidar PUBLIC Eigen3::Eigen PRIVATE ${OCTOMAP_LIBRARIES})
target_include_directories(lidar PRIVATE ${OCTOMAP_INCLUDE_DIRS})

# lidar_validation: the LiDAR checks of the relative motions between stations
# (grid consistency, then cycle checks) and their rejections in COLMAP's
# database. Joins the LiDAR core with the stations (stereo_rig, colmap_ext).
add_library(lidar_validation pair_validation.cc)
target_include_directories(lidar_validation PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lidar_validation PUBLIC lidar stereo_rig colmap_ext Threads::Threads)
