# lidar: scans, occupancy grids and LiDAR residuals. Plain Eigen containers;
# no COLMAP formats (PCL and OctoMap will stay behind adapters in here).
add_library(lidar
  cell_key.cc
  occupancy_grid.cc
  octomap_grid.cc
  point_cloud.cc
  scan_io.cc
  scan_planes.cc
)
target_include_directories(lidar PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lidar PUBLIC Eigen3::Eigen PRIVATE ${OCTOMAP_LIBRARIES})
# PCL's KD-tree only (scan_planes.cc): PCL_KDTREE_LIBRARIES is the imported
# target pcl_kdtree, which carries its include directories and pulls in
# pcl_common and FLANN. Not ${PCL_LIBRARIES}: that adds pcl_io's OpenNI, libusb
# and Boost to every program linking this (static) library.
target_link_libraries(lidar PRIVATE ${PCL_KDTREE_LIBRARIES})
target_include_directories(lidar PRIVATE ${OCTOMAP_INCLUDE_DIRS})

# lidar_validation: the LiDAR checks of the relative motions between stations
# (grid consistency, then cycle checks) and their rejections in COLMAP's
# database. Joins the LiDAR core with the stations (stereo_rig, colmap_ext).
add_library(lidar_validation pair_validation.cc image_consistency.cc)
target_include_directories(lidar_validation PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lidar_validation PUBLIC lidar stereo_rig colmap_ext Threads::Threads)

# lidar_refinement: the rounds of the joint LiDAR-camera bundle adjustment,
# associating key points and visual points with the scans' planes at the
# current poses and solving with stereo_rig's joint bundle adjustment.
add_library(lidar_refinement joint_refinement.cc)
target_include_directories(lidar_refinement PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lidar_refinement PUBLIC lidar stereo_rig colmap_ext Threads::Threads)
