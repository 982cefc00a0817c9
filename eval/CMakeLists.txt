# eval: scoring against ground truth: a model's poses (colmap_lidar_eval), the
# validation methods of the paper's Table I, and what COLMAP's matching found.
add_library(eval
  evaluation.cc
  match_report.cc
  validation_report.cc
)
target_include_directories(eval PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(eval PUBLIC sfm stereo_rig colmap_ext base nlohmann_json::nlohmann_json)
