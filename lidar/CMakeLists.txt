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
