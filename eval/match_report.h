// What COLMAP's feature matching found on a dataset with ground truth:
// features per image, inliers per station pair, and the verified image pairs
// between stations that see no common surface (false matches, e.g. caused by
// repeated signs). Reads the database, ground_truth/rig.json (image prefixes),
// ground_truth/overlap.csv and, if present, ground_truth/synth.json (the
// sign designs each station sees).
#pragma once

#include <iosfwd>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace colmap_lidar {

struct StationPairMatches {
  std::string station_i, station_j;   // station_i < station_j
  int num_verified_image_pairs = 0;   // of the 4 image pairs between them
  size_t num_inliers = 0;             // summed over those image pairs
  double overlap = 0;                 // max of the two overlap fractions
  bool same_sign_seen = false;        // both stations see one repeated sign design
};

struct MatchReport {
  std::map<std::string, size_t> keypoints_per_image;
  std::vector<StationPairMatches> pairs;   // station pairs with a verified image pair
  std::vector<StationPairMatches> false_pairs;  // ... of those, without overlap
  size_t num_overlapping_station_pairs = 0;     // in overlap.csv
  size_t num_overlapping_pairs_verified = 0;    // of those, with a verified image pair
  size_t num_stereo_pairs_verified = 0;         // left-right of one station
  size_t num_stations = 0;
};

// Throws std::runtime_error naming the file that cannot be read.
// A dataset's ground_truth/overlap.csv: per station pair (names in order,
// the smaller first) the larger of its two overlap fractions.
std::map<std::pair<std::string, std::string>, double> ReadStationOverlaps(const std::string& path);

MatchReport ComputeMatchReport(const std::string& database_path,
                               const std::string& ground_truth_path);
nlohmann::ordered_json MatchReportToJson(const MatchReport& report);
void PrintMatchReport(const MatchReport& report, std::ostream& out);

}  // namespace colmap_lidar
