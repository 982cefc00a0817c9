# lidar: scans, occupancy grids, planes. Plain Eigen containers; no database,
# stations, CSV or image geometry (PCL and OctoMap stay behind adapters here).
add_library(lidar
  cell_key.cc
  occupancy_grid.cc
  octomap_grid.cc
  point_cloud.cc
  scan_io.cc
  scan_planes.cc
  scan_registration.cc
)
target_include_directories(lidar PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lidar PUBLIC base PRIVATE ${OCTOMAP_LIBRARIES})
# PCL's KD-tree (scan_registration.cc) and FLANN's, directly (scan_planes.cc):
# PCL_KDTREE_LIBRARIES is the imported target pcl_kdtree, which carries its
# include directories and pulls in pcl_common and FLANN; lz4 for FLANN's
# header. Not ${PCL_LIBRARIES}: that adds pcl_io's OpenNI, libusb and Boost to
# every program linking this (static) library.
target_link_libraries(lidar PRIVATE ${PCL_KDTREE_LIBRARIES} ${LZ4_LIBRARY})
# PCL's Generalized ICP (scan_registration.cc): the imported target
# pcl_registration (with pcl_search, pcl_kdtree and pcl_common behind it).
target_link_libraries(lidar PRIVATE ${PCL_REGISTRATION_LIBRARIES})
# GCC 12 reports a false -Warray-bounds in Eigen's float Umeyama and PCL's SVD
# estimation, which GICP instantiates (an unaligned 4-float load of a 3-float
# vector, inlined); a pragma cannot reach it, since Eigen/Geometry comes in
# through base/rigid3.h first.
set_source_files_properties(scan_registration.cc PROPERTIES COMPILE_OPTIONS -Wno-array-bounds)
target_include_directories(lidar PRIVATE ${OCTOMAP_INCLUDE_DIRS})
