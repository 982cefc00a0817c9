# stereo_rig: stations (left + right image + scan), the rig config, and (to
# come) relative motion between stations. Reads COLMAP data via colmap_ext.
add_library(stereo_rig
  rig_config.cc
)
target_include_directories(stereo_rig PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(stereo_rig
  PUBLIC colmap_ext
  PRIVATE nlohmann_json::nlohmann_json
)
