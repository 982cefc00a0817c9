// Runs COLMAP's own feature extraction and matching on a dataset in the
// project's layout (docs/DATASET_FORMAT.md), with the intrinsics of its
// rig.json: the first stage of the pipeline, done by COLMAP unchanged.
// Matching is either exhaustive or of a given list of image pairs (COLMAP's
// matches_importer), for example the one sfm/pair_selection.h chooses.
#pragma once

#include <iosfwd>
#include <string>

namespace colmap_lidar {

struct ColmapMatchingOptions {
  std::string colmap_path = "colmap";  // the COLMAP program
  int max_num_features = 8192;         // --SiftExtraction.max_num_features
  int num_threads = -1;                // COLMAP's threads; -1 = all cores
  bool Check(std::string* error) const;
};

// Throws std::runtime_error "PATH: exists; colmap-lidar does not add to an
// existing database ..." if a file is at `database_path`.
void RequireNoDatabase(const std::string& database_path);

// Creates `database_path` (which must not exist: RequireNoDatabase) from DATASET/images with one
// camera per folder (left/, right/) and sets each camera's model and
// parameters from DATASET/rig.json where it gives them. COLMAP's output goes
// to <database>.feature_extractor.log beside the database. Throws
// std::runtime_error naming the file or the failing COLMAP command.
void RunColmapFeatureExtraction(const std::string& dataset_path,
                                const std::string& database_path,
                                const ColmapMatchingOptions& options, std::ostream* log);

// Matches every image pair of the database (colmap exhaustive_matcher), with
// COLMAP's geometric verification; its output goes to
// <database>.exhaustive_matcher.log.
void RunColmapExhaustiveMatching(const std::string& database_path,
                                 const ColmapMatchingOptions& options, std::ostream* log);

// Matches the image pairs of `match_list_path` (one "NAME1 NAME2" a line;
// colmap matches_importer --match_type pairs), with COLMAP's geometric
// verification; its output goes to <database>.matches_importer.log.
void RunColmapMatchesImporter(const std::string& database_path,
                              const std::string& match_list_path,
                              const ColmapMatchingOptions& options, std::ostream* log);

}  // namespace colmap_lidar
