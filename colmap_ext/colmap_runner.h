// Runs COLMAP's own feature extraction and exhaustive matching on a dataset
// in the project's layout (docs/DATASET_FORMAT.md), with the intrinsics of
// its rig.json: the first stage of the pipeline, done by COLMAP unchanged.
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

// Creates `database_path` (which must not exist) from DATASET/images with one
// camera per folder (left/, right/), sets each camera's model and parameters
// from DATASET/rig.json where it gives them, and matches all pairs. COLMAP's
// output goes to <database>.feature_extractor.log and
// <database>.exhaustive_matcher.log beside the database. Throws
// std::runtime_error naming the file or the failing COLMAP command.
void RunColmapMatching(const std::string& dataset_path, const std::string& database_path,
                       const ColmapMatchingOptions& options, std::ostream* log);

}  // namespace colmap_lidar
