# colmap_ext: COLMAP's interfaces as this project meets them (database,
# camera models, sparse models, rigid transforms). Depends on Eigen and SQLite
# only; everything else in the project reads COLMAP data through it.
add_library(colmap_ext
  atomic_file.cc
  camera_models.cc
  csv.cc
  database.cc
  rigid3.cc
  sparse_model.cc
)
target_include_directories(colmap_ext PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(colmap_ext
  PUBLIC Eigen3::Eigen
  PRIVATE SQLite::SQLite3
)
