#include "eval/match_report.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <ostream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "base/csv.h"
#include "colmap_ext/database.h"
#include "colmap_ext/rig_config.h"

namespace colmap_lidar {
std::map<std::pair<std::string, std::string>, double> ReadStationOverlaps(const std::string& path) {
  std::map<std::pair<std::string, std::string>, double> overlaps;
  for (const CsvRow& row : ReadCsvTable(path, "station_i,station_j,fraction_i_in_j,fraction_j_in_i",
                                        "overlap table")) {
    overlaps[std::minmax(row.fields[0], row.fields[1])] =
        std::max(CsvNumber(path, row, 2), CsvNumber(path, row, 3));
  }
  return overlaps;
}

namespace {

// "left/000012.png" -> "000012" for prefix "left/".
std::string StationOf(const std::string& image_name, const std::string& prefix) {
  std::string rest = image_name.substr(prefix.size());
  const size_t dot = rest.rfind('.');
  return dot == std::string::npos ? rest : rest.substr(0, dot);
}


// Station -> the repeated sign designs it sees (synth.json's
// "sign_designs_seen"); empty where the file or the entry is absent.
std::map<std::string, std::set<int>> ReadSignsSeen(const std::string& path) {
  std::map<std::string, std::set<int>> seen;
  std::ifstream in(path);
  if (!in) return seen;
  const nlohmann::json info = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!info.is_object() || !info.contains("sign_designs_seen")) return seen;
  for (const auto& [station, designs] : info["sign_designs_seen"].items()) {
    for (const auto& d : designs) seen[station].insert(d.get<int>());
  }
  return seen;
}

bool SeeSameSign(const std::map<std::string, std::set<int>>& seen, const std::string& a,
                 const std::string& b) {
  const auto ia = seen.find(a), ib = seen.find(b);
  if (ia == seen.end() || ib == seen.end()) return false;
  for (int design : ia->second) {
    if (ib->second.count(design)) return true;
  }
  return false;
}

// Inliers over a station pair above which a false pair is no chance match.
constexpr size_t kStrongInliers = 100;

nlohmann::ordered_json PairJson(const StationPairMatches& p) {
  return {{"station_i", p.station_i},
          {"station_j", p.station_j},
          {"num_verified_image_pairs", p.num_verified_image_pairs},
          {"num_inliers", p.num_inliers},
          {"overlap", p.overlap},
          {"same_sign_seen", p.same_sign_seen}};
}

}  // namespace

MatchReport ComputeMatchReport(const std::string& database_path,
                               const std::string& ground_truth_path) {
  namespace fs = std::filesystem;
  const RigConfig rig = ReadRigConfig((fs::path(ground_truth_path) / "rig.json").string());
  const auto overlaps = ReadStationOverlaps((fs::path(ground_truth_path) / "overlap.csv").string());
  const auto signs_seen = ReadSignsSeen((fs::path(ground_truth_path) / "synth.json").string());
  const Database db = Database::Open(database_path);

  MatchReport report;
  report.num_overlapping_station_pairs = overlaps.size();
  std::map<uint32_t, std::string> station_of_image;
  std::set<std::string> stations;
  for (const DatabaseImage& image : db.ReadAllImages()) {
    report.keypoints_per_image[image.name] = db.ReadKeypoints(image.image_id).size();
    const int camera = rig.CameraIndexForImage(image.name);
    if (camera < 0) continue;  // not a rig image
    const std::string station =
        StationOf(image.name, rig.cameras[static_cast<size_t>(camera)].image_prefix);
    station_of_image[image.image_id] = station;
    stations.insert(station);
  }
  report.num_stations = stations.size();

  std::map<std::pair<std::string, std::string>, StationPairMatches> by_pair;
  for (const TwoViewGeometryRow& row : db.ReadAllTwoViewGeometries()) {
    if (row.geometry.inlier_matches.empty()) continue;
    const auto a = station_of_image.find(row.image_id1);
    const auto b = station_of_image.find(row.image_id2);
    if (a == station_of_image.end() || b == station_of_image.end()) continue;
    if (a->second == b->second) {
      ++report.num_stereo_pairs_verified;
      continue;
    }
    const auto key = std::minmax(a->second, b->second);
    StationPairMatches& p = by_pair[key];
    p.station_i = key.first;
    p.station_j = key.second;
    ++p.num_verified_image_pairs;
    p.num_inliers += row.geometry.inlier_matches.size();
  }
  for (auto& [key, p] : by_pair) {
    const auto overlap = overlaps.find(key);
    p.overlap = overlap == overlaps.end() ? 0.0 : overlap->second;
    p.same_sign_seen = SeeSameSign(signs_seen, p.station_i, p.station_j);
    if (overlap == overlaps.end()) {
      report.false_pairs.push_back(p);
    } else {
      ++report.num_overlapping_pairs_verified;
    }
    report.pairs.push_back(p);
  }
  return report;
}

nlohmann::ordered_json MatchReportToJson(const MatchReport& report) {
  nlohmann::ordered_json json;
  json["num_stations"] = report.num_stations;
  json["num_images"] = report.keypoints_per_image.size();
  json["keypoints_per_image"] = report.keypoints_per_image;
  json["num_stereo_pairs_verified"] = report.num_stereo_pairs_verified;
  json["num_overlapping_station_pairs"] = report.num_overlapping_station_pairs;
  json["num_overlapping_pairs_verified"] = report.num_overlapping_pairs_verified;
  json["num_false_station_pairs"] = report.false_pairs.size();
  json["station_pairs"] = nlohmann::ordered_json::array();
  for (const auto& p : report.pairs) json["station_pairs"].push_back(PairJson(p));
  json["false_station_pairs"] = nlohmann::ordered_json::array();
  for (const auto& p : report.false_pairs) json["false_station_pairs"].push_back(PairJson(p));
  return json;
}

void PrintMatchReport(const MatchReport& report, std::ostream& out) {
  size_t min_kp = SIZE_MAX, max_kp = 0, sum_kp = 0;
  for (const auto& [name, n] : report.keypoints_per_image) {
    min_kp = std::min(min_kp, n);
    max_kp = std::max(max_kp, n);
    sum_kp += n;
  }
  const size_t num_images = report.keypoints_per_image.size();
  out << "images: " << num_images << ", features per image: min " << (num_images ? min_kp : 0)
      << ", mean " << (num_images ? sum_kp / num_images : 0) << ", max " << max_kp << "\n";
  out << "stereo pairs verified: " << report.num_stereo_pairs_verified << " of "
      << report.num_stations << "\n";
  out << "overlapping station pairs (ground truth): " << report.num_overlapping_station_pairs
      << ", with a verified image pair: " << report.num_overlapping_pairs_verified << "\n";
  out << "station_i station_j overlap verified_image_pairs inliers\n";
  for (const auto& p : report.pairs) {
    if (p.overlap == 0) continue;
    out << "  " << p.station_i << " " << p.station_j << " " << std::fixed << std::setprecision(3)
        << p.overlap << " " << p.num_verified_image_pairs << " " << p.num_inliers << "\n";
  }
  size_t strong = 0, strong_sign = 0, with_sign = 0;
  for (const auto& p : report.false_pairs) {
    with_sign += p.same_sign_seen ? 1 : 0;
    if (p.num_inliers >= kStrongInliers) {
      ++strong;
      strong_sign += p.same_sign_seen ? 1 : 0;
    }
  }
  out << "verified pairs between stations that do not overlap: " << report.false_pairs.size()
      << " (" << with_sign << " where both see the same repeated sign); with at least "
      << kStrongInliers << " inliers: " << strong << " (" << strong_sign
      << " where both see the same repeated sign)\n";
  for (const auto& p : report.false_pairs) {
    out << "  " << p.station_i << " " << p.station_j << ": " << p.num_verified_image_pairs
        << " image pairs, " << p.num_inliers << " inliers"
        << (p.same_sign_seen ? " (both see the same repeated sign)" : "") << "\n";
  }
}

}  // namespace colmap_lidar
