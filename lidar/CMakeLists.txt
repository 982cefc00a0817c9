# lidar: scans, occupancy grids, planes. Plain Eigen containers; no database,
# stations, CSV or image geometry (PCL and OctoMap stay behind adapters here).
add_library(lidar
  cell_key.cc
  occupancy_grid.cc
  octomap_grid.cc
  point_cloud.cc
  scan_io.cc
  scan_planes.cc
)
target_include_directories(lidar PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lidar PUBLIC base PRIVATE ${OCTOMAP_LIBRARIES})
# PCL's KD-tree only (scan_planes.cc): PCL_KDTREE_LIBRARIES is the imported
# target pcl_kdtree, which carries its include directories and pulls in
# pcl_common and FLANN. Not ${PCL_LIBRARIES}: that adds pcl_io's OpenNI, libusb
# and Boost to every program linking this (static) library.
target_link_libraries(lidar PRIVATE ${PCL_KDTREE_LIBRARIES})
target_include_directories(lidar PRIVATE ${OCTOMAP_INCLUDE_DIRS})
