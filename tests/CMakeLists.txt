include(GoogleTest)

# Per-test time limit: 900 s, four times that under the sanitizers (ASan
# makes the end-to-end tests and the scan registrations 5-10x slower).
if(COLMAP_LIDAR_SANITIZE)
  set(colmap_lidar_test_timeout 3600)
else()
  set(colmap_lidar_test_timeout 900)
endif()

# colmap_lidar_add_test(NAME SOURCES ... LIBS ...)
function(colmap_lidar_add_test name)
  cmake_parse_arguments(ARG "" "COST" "SOURCES;LIBS" ${ARGN})
  # COST: ctest starts costlier tests first under --parallel (a clean build
  # has no timing history to go by).
  if(NOT ARG_COST)
    set(ARG_COST 0)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} test_support GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    COLMAP_LIDAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    COLMAP_LIDAR_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
    COLMAP_LIDAR_MAPPER_EXE="$<TARGET_FILE:colmap_lidar_mapper>"
    COLMAP_LIDAR_TOOLS_DIR="$<TARGET_FILE_DIR:colmap_lidar_mapper>")
  add_dependencies(${name} colmap_lidar_mapper colmap_lidar_synth colmap_lidar_eval
                   colmap_lidar_match_report colmap_lidar_convert_kitti)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT ${colmap_lidar_test_timeout} COST ${ARG_COST})
endfunction()

# Helpers shared by the tests: temporary folders, running programs.
add_library(test_support STATIC test_support.cc scan_scenes.cc)
target_include_directories(test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(test_support PUBLIC base GTest::gtest GTest::gmock)

# Unit tests, one binary per library (base_test, colmap_ext_test, lidar_test,
# stereo_rig_test, sfm_test, eval_test, datasets_test); the generated scenes
# of datasets/ serve as test data for the layers below them. Integration
# tests, apart: the programs and COLMAP itself (colmap_interop_test,
# mapper_cli_test, tools_cli_test) and the whole pipeline end to end
# (lidar_mapper_test; on KITTI's real data, kitti_sequence_test).
colmap_lidar_add_test(base_test
  SOURCES rigid3_test.cc parallel_test.cc union_find_test.cc csv_test.cc rays_test.cc
          recording_stream_test.cc
  LIBS base)

colmap_lidar_add_test(colmap_ext_test
  SOURCES camera_models_test.cc database_test.cc sparse_model_test.cc rig_config_test.cc
  LIBS colmap_ext SQLite::SQLite3)

colmap_lidar_add_test(lidar_test
  SOURCES point_cloud_test.cc occupancy_grid_test.cc scan_io_test.cc scan_planes_test.cc
          cell_key_test.cc scan_registration_test.cc
  LIBS lidar)

colmap_lidar_add_test(stereo_rig_test
  SOURCES stations_test.cc relative_motion_test.cc residual_jacobians_test.cc
  LIBS stereo_rig)

colmap_lidar_add_test(sfm_test
  SOURCES relative_motions_csv_test.cc pair_validation_test.cc image_consistency_test.cc
          descriptor_cosines_test.cc
          cycle_check_test.cc global_poses_test.cc triangulation_test.cc
          joint_bundle_adjustment_test.cc joint_refinement_test.cc pair_selection_test.cc
          cloud_colors_test.cc lidar_backbone_test.cc
  LIBS sfm datasets)

colmap_lidar_add_test(eval_test
  SOURCES evaluation_test.cc
  LIBS eval datasets)

colmap_lidar_add_test(datasets_test
  SOURCES synth_test.cc kitti_converter_test.cc
  LIBS datasets sfm)

# Integration: COLMAP itself, the programs as a user runs them, end to end.
colmap_lidar_add_test(colmap_interop_test
  SOURCES colmap_interop_test.cc
  LIBS colmap_ext datasets nlohmann_json::nlohmann_json SQLite::SQLite3)

colmap_lidar_add_test(mapper_cli_test
  SOURCES mapper_cli_test.cc
  LIBS colmap_ext nlohmann_json::nlohmann_json SQLite::SQLite3)

colmap_lidar_add_test(tools_cli_test
  SOURCES tools_cli_test.cc
  LIBS eval nlohmann_json::nlohmann_json)

colmap_lidar_add_test(lidar_mapper_test
  SOURCES lidar_mapper_test.cc
  LIBS sfm eval datasets nlohmann_json::nlohmann_json)

# KITTI 02 end to end (COLMAP's extraction and matching, the mapper twice:
# about 2.5 minutes), skipped where ../shared has no sample; started first.
colmap_lidar_add_test(kitti_sequence_test
  SOURCES kitti_sequence_test.cc
  LIBS colmap_ext eval
  COST 900)

# Fuzz targets; as tests, each replays its seed corpus.
add_subdirectory(fuzz)

# The layering check itself: the tree passes, forbidden includes fail.
add_test(NAME Layers.AForbiddenIncludeFailsTheCheck
         COMMAND bash ${PROJECT_SOURCE_DIR}/tests/check_layers_test.sh)

# Crash safety (issue 14): the mapper, filter_pairs and apply_rig killed with
# SIGKILL at random points, 20 times each, leave the database as it was or
# fully updated and no partial model (a few minutes). Needs the colmap and
# sqlite3 programs; without them the script exits 77 and the test is skipped.
# Under the sanitizers (scripts/run_tests.sh --sanitize) every run of the
# programs is several times slower: 5 kills each there, for the sanitizers'
# sake; the 20 of the issue run in the normal build.
if(COLMAP_LIDAR_SANITIZE)
  set(crash_safety_kills 5)
  set(crash_safety_timeout 2400)
else()
  set(crash_safety_kills 20)
  set(crash_safety_timeout 900)
endif()
add_test(NAME CrashSafety.KilledCommandsLeaveTheDatabaseWholeAndNoPartialModel
         COMMAND bash ${PROJECT_SOURCE_DIR}/tests/crash_safety_test.sh
                 $<TARGET_FILE_DIR:colmap_lidar_mapper> ${crash_safety_kills})
set_tests_properties(CrashSafety.KilledCommandsLeaveTheDatabaseWholeAndNoPartialModel
                     PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT ${crash_safety_timeout} COST 1000)

# report.html of the mapper and of filter_pairs.
colmap_lidar_add_test(report_test
  SOURCES report_test.cc
  LIBS report nlohmann_json::nlohmann_json)
