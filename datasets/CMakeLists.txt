# datasets: data with ground truth in the project's dataset layout: the
# synthetic scene generator (synth/), the KITTI odometry converter and the
# textured-wall demo images the COLMAP tests use.
add_library(datasets
  demo_images.cc
  kitti_converter.cc
  stb_image_write_impl.cc
  synth/dataset.cc
  synth/render.cc
  synth/scene.cc
  synth/world.cc
)
set_source_files_properties(stb_image_write_impl.cc PROPERTIES COMPILE_OPTIONS -w)
target_include_directories(datasets PUBLIC ${PROJECT_SOURCE_DIR} PRIVATE ${STB_INCLUDE_DIR})
target_link_libraries(datasets
  PUBLIC colmap_ext lidar base
  PRIVATE nlohmann_json::nlohmann_json Threads::Threads)
