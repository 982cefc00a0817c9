# Command-line programs, each a thin layer over library functions.

add_library(stb_image_write STATIC stb_image_write_impl.cc)
target_include_directories(stb_image_write PUBLIC ${STB_INCLUDE_DIR})
target_compile_options(stb_image_write PRIVATE -w)

# Textured-plane stereo images with known poses (interop demo, tests).
add_library(demo_images STATIC demo_images.cc)
target_include_directories(demo_images PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(demo_images PUBLIC colmap_ext PRIVATE stb_image_write)

add_library(mapper_commands STATIC mapper_commands.cc)
target_include_directories(mapper_commands PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mapper_commands PUBLIC colmap_ext stereo_rig nlohmann_json::nlohmann_json)

add_executable(colmap_lidar_mapper colmap_lidar_mapper_main.cc)
target_link_libraries(colmap_lidar_mapper PRIVATE mapper_commands CLI11::CLI11)

add_executable(colmap_lidar_demo_images colmap_lidar_demo_images_main.cc)
target_link_libraries(colmap_lidar_demo_images PRIVATE demo_images CLI11::CLI11)

install(TARGETS colmap_lidar_mapper colmap_lidar_demo_images RUNTIME DESTINATION bin)
