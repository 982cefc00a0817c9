# base: primitives every layer uses and none of the project's headers: rigid
# transforms (Rigid3d), union-find, the atomic file writer, CSV reading, the
# worker-thread helper, the allocator setting of the programs, the stream
# that records warnings.
add_library(base
  allocator.cc
  atomic_file.cc
  csv.cc
  rays.cc
  recording_stream.cc
  rigid3.cc
)
target_include_directories(base PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(base PUBLIC Eigen3::Eigen Threads::Threads)
