# Fuzz targets (issue 14). Each *_fuzzer.cc defines LLVMFuzzerTestOneInput.
# With COLMAP_LIDAR_FUZZ (clang; scripts/fuzz.sh configures it) they are
# libFuzzer binaries; otherwise each is linked with replay_main.cc and ctest
# replays its seed corpus (tests/fuzz/corpus/NAME), under the sanitizers too
# in the --sanitize build.
set(COLMAP_LIDAR_FUZZ_TARGETS
  scan_pcd     lidar
  scan_ply     lidar
  scan_kitti   lidar
  rig_config   colmap_ext
  csv          sfm
  database_blob colmap_ext
  sparse_model colmap_ext
)
set(fuzz_target_names "")
list(LENGTH COLMAP_LIDAR_FUZZ_TARGETS n)
math(EXPR last "${n} - 1")
foreach(i RANGE 0 ${last} 2)
  math(EXPR j "${i} + 1")
  list(GET COLMAP_LIDAR_FUZZ_TARGETS ${i} name)
  list(GET COLMAP_LIDAR_FUZZ_TARGETS ${j} lib)
  set(exe ${name}_fuzzer)
  if(COLMAP_LIDAR_FUZZ)
    add_executable(${exe} ${name}_fuzzer.cc)
    target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${exe} ${name}_fuzzer.cc replay_main.cc)
  endif()
  target_include_directories(${exe} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${exe} PRIVATE ${lib})
  if(name STREQUAL "database_blob")
    target_link_libraries(${exe} PRIVATE SQLite::SQLite3)
  endif()
  list(APPEND fuzz_target_names ${exe})
  if(NOT COLMAP_LIDAR_FUZZ)
    add_test(NAME Fuzz.${name}.SeedCorpusReplaysWithoutFinding
             COMMAND ${exe} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  endif()
endforeach()
add_custom_target(fuzz_targets DEPENDS ${fuzz_target_names})
