# colmap_ext: COLMAP's formats and interfaces only: the database, sparse
# models, camera models, the rig config, images as COLMAP's image folder holds
# them, and the `colmap` program run as a child process.
add_library(colmap_ext
  camera_models.cc
  colmap_runner.cc
  database.cc
  rig_config.cc
  sparse_model.cc
  stb_image_impl.cc
)
set_source_files_properties(stb_image_impl.cc PROPERTIES COMPILE_OPTIONS -w)
target_include_directories(colmap_ext PUBLIC ${PROJECT_SOURCE_DIR} ${STB_INCLUDE_DIR})
target_link_libraries(colmap_ext
  PUBLIC base
  PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json
)
