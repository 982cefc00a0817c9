# Command-line programs, each a thin layer over library functions.

add_library(stb_image_write STATIC stb_image_write_impl.cc stb_image_impl.cc)
target_include_directories(stb_image_write PUBLIC ${STB_INCLUDE_DIR})
target_compile_options(stb_image_write PRIVATE -w)

# Textured-wall stereo images with known poses: a quick scene for the tests
# that drive colmap (tools/synth is the full generator).
add_library(demo_images STATIC demo_images.cc)
target_include_directories(demo_images PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(demo_images PUBLIC colmap_ext PRIVATE stb_image_write)

add_library(mapper_commands STATIC mapper_commands.cc colmap_runner.cc)
target_include_directories(mapper_commands PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(mapper_commands PUBLIC colmap_ext stereo_rig lidar_validation lidar_mapper nlohmann_json::nlohmann_json)

# The pipeline of colmap_lidar_mapper without subcommand (the paper's Fig. 2).
add_library(lidar_mapper STATIC lidar_mapper.cc)
target_include_directories(lidar_mapper PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lidar_mapper
  PUBLIC colmap_ext stereo_rig lidar_validation lidar_refinement
  PRIVATE nlohmann_json::nlohmann_json stb_image_write)

add_executable(colmap_lidar_mapper colmap_lidar_mapper_main.cc)
target_link_libraries(colmap_lidar_mapper PRIVATE mapper_commands lidar_mapper CLI11::CLI11)

install(TARGETS colmap_lidar_mapper RUNTIME DESTINATION bin)

# Synthetic datasets with ground truth (scene, rendering, LiDAR, writer).
add_library(synth STATIC
  synth/dataset.cc
  synth/render.cc
  synth/scene.cc
  synth/world.cc
)
target_include_directories(synth PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(synth
  PUBLIC colmap_ext lidar
  PRIVATE stereo_rig stb_image_write nlohmann_json::nlohmann_json Threads::Threads)

add_executable(colmap_lidar_synth colmap_lidar_synth_main.cc)
target_link_libraries(colmap_lidar_synth PRIVATE synth CLI11::CLI11)
install(TARGETS colmap_lidar_synth RUNTIME DESTINATION bin)

# KITTI odometry -> the project's dataset layout.
add_library(kitti_converter STATIC kitti_converter.cc)
target_include_directories(kitti_converter PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(kitti_converter PUBLIC colmap_ext stereo_rig)
add_executable(colmap_lidar_convert_kitti colmap_lidar_convert_kitti_main.cc)
target_link_libraries(colmap_lidar_convert_kitti PRIVATE kitti_converter CLI11::CLI11)
install(TARGETS colmap_lidar_convert_kitti RUNTIME DESTINATION bin)

# What COLMAP's matching found on a dataset with ground truth.
add_library(match_report STATIC match_report.cc)
target_include_directories(match_report PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(match_report PUBLIC nlohmann_json::nlohmann_json PRIVATE colmap_ext stereo_rig)
add_executable(colmap_lidar_match_report colmap_lidar_match_report_main.cc)
target_link_libraries(colmap_lidar_match_report PRIVATE match_report CLI11::CLI11)

# The evaluator: any COLMAP model against a dataset's ground truth.
add_library(evaluation STATIC evaluation.cc)
target_include_directories(evaluation PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(evaluation PUBLIC colmap_ext stereo_rig nlohmann_json::nlohmann_json)
add_executable(colmap_lidar_eval colmap_lidar_eval_main.cc)
target_link_libraries(colmap_lidar_eval PRIVATE evaluation CLI11::CLI11)
install(TARGETS colmap_lidar_eval colmap_lidar_match_report RUNTIME DESTINATION bin)

add_executable(colmap_lidar_eval_motions colmap_lidar_eval_motions_main.cc)
target_link_libraries(colmap_lidar_eval_motions PRIVATE colmap_ext stereo_rig match_report CLI11::CLI11)

# The paper's Table I: validation methods against ground-truth labels.
add_library(validation_report STATIC validation_report.cc)
target_include_directories(validation_report PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(validation_report
  PUBLIC lidar_validation nlohmann_json::nlohmann_json PRIVATE colmap_ext stereo_rig)
add_executable(colmap_lidar_eval_validation colmap_lidar_eval_validation_main.cc)
target_link_libraries(colmap_lidar_eval_validation PRIVATE validation_report CLI11::CLI11)
install(TARGETS colmap_lidar_eval_validation RUNTIME DESTINATION bin)

# Timing of the scan occupancy grid and the consistency check (scripts/bench_grid.sh).
add_executable(colmap_lidar_bench_grid colmap_lidar_bench_grid_main.cc)
target_link_libraries(colmap_lidar_bench_grid PRIVATE lidar CLI11::CLI11)
