# tools: the programs, each a main() with its flag table over library
# functions (no algorithm lives here).

add_executable(colmap_lidar_mapper colmap_lidar_mapper_main.cc)
target_link_libraries(colmap_lidar_mapper PRIVATE report sfm CLI11::CLI11)

add_executable(colmap_lidar_synth colmap_lidar_synth_main.cc)
target_link_libraries(colmap_lidar_synth PRIVATE datasets CLI11::CLI11)

add_executable(colmap_lidar_convert_kitti colmap_lidar_convert_kitti_main.cc)
target_link_libraries(colmap_lidar_convert_kitti PRIVATE datasets CLI11::CLI11)

add_executable(colmap_lidar_eval colmap_lidar_eval_main.cc)
target_link_libraries(colmap_lidar_eval PRIVATE eval CLI11::CLI11)

add_executable(colmap_lidar_match_report colmap_lidar_match_report_main.cc)
target_link_libraries(colmap_lidar_match_report PRIVATE eval CLI11::CLI11)

add_executable(colmap_lidar_eval_motions colmap_lidar_eval_motions_main.cc)
target_link_libraries(colmap_lidar_eval_motions PRIVATE eval CLI11::CLI11)

# The paper's Table I: validation methods against ground-truth labels.
add_executable(colmap_lidar_eval_validation colmap_lidar_eval_validation_main.cc)
target_link_libraries(colmap_lidar_eval_validation PRIVATE eval CLI11::CLI11)

# Timing of the scan occupancy grid and the consistency check (scripts/bench_grid.sh).
add_executable(colmap_lidar_bench_grid colmap_lidar_bench_grid_main.cc)
target_link_libraries(colmap_lidar_bench_grid PRIVATE lidar CLI11::CLI11)

install(TARGETS colmap_lidar_mapper colmap_lidar_synth colmap_lidar_convert_kitti
                colmap_lidar_eval colmap_lidar_match_report colmap_lidar_eval_validation
        RUNTIME DESTINATION bin)
