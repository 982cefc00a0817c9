// colmap_lidar_eval_motions: a relative-motion table (relative_motions'
// CSV) against a dataset's ground truth: per station pair the rotation,
// translation and scale errors of left_j_from_left_i, split into pairs that
// truly overlap (ground_truth/overlap.csv) and pairs that do not.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>

#include "colmap_ext/sparse_model.h"
#include "sfm/relative_motions.h"
#include "eval/match_report.h"
#include "tools/cli.h"

namespace {

using colmap_lidar::Rigid3d;


}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"colmap_lidar_eval_motions: relative motions against ground truth"};
  std::string motions_path, ground_truth_path;
  double max_rotation_deg = 0.5, max_translation_m = 0.05;
  app.add_option("--motions_path", motions_path, "relative_motions CSV")->required();
  app.add_option("--ground_truth_path", ground_truth_path, "DATASET/ground_truth")->required();
  app.add_option("--max_rotation_deg", max_rotation_deg, "a motion within this and")
      ->capture_default_str();
  app.add_option("--max_translation_m", max_translation_m, "this of the truth is correct")
      ->capture_default_str();
  if (const auto exit_code = colmap_lidar::ParseCommandLine(app, argc, argv)) return *exit_code;
  try {
    const colmap_lidar::SparseModel truth = colmap_lidar::ReadSparseModel(ground_truth_path);
    std::map<std::string, Rigid3d> left_from_world;
    for (const auto& [id, image] : truth.images) {
      if (image.name.rfind("left/", 0) == 0) {
        const std::string stem = image.name.substr(5, image.name.rfind('.') - 5);
        left_from_world[stem] = image.cam_from_world;
      }
    }
    // Without overlap.csv (real data) every pair counts as overlapping.
    const std::string overlap_path = ground_truth_path + "/overlap.csv";
    const bool has_overlap = std::ifstream(overlap_path).good();
    std::map<std::pair<std::string, std::string>, double> overlap;
    if (has_overlap) overlap = colmap_lidar::ReadStationOverlaps(overlap_path);
    const std::vector<colmap_lidar::RelativeMotionRecord> rows =
        colmap_lidar::ReadRelativeMotionsCsv(motions_path);
    int correct[2] = {0, 0}, total[2] = {0, 0};
    int consecutive = 0, consecutive_correct = 0;
    double max_rot = 0, max_trans = 0, max_scale = 0;
    std::cout << "station_i station_j view_type overlap rotation_deg translation_m scale_error\n";
    for (const colmap_lidar::RelativeMotionRecord& r : rows) {
      const Rigid3d& estimate = r.left_j_from_left_i;
      const Rigid3d actual =
          left_from_world.at(r.station_j) * left_from_world.at(r.station_i).Inverse();
      const double rot = colmap_lidar::RotationDistanceDeg(estimate.rotation, actual.rotation);
      const double trans = (estimate.translation - actual.translation).norm();
      const double scale = estimate.translation.norm() / actual.translation.norm() - 1;
      const auto o = overlap.find(std::minmax(r.station_i, r.station_j));
      const int overlapping = !has_overlap || o != overlap.end() ? 1 : 0;
      ++total[overlapping];
      const bool ok = rot < max_rotation_deg && trans < max_translation_m;
      correct[overlapping] += ok ? 1 : 0;
      if (std::stoi(r.station_j) == std::stoi(r.station_i) + 1) {
        ++consecutive;
        consecutive_correct += ok ? 1 : 0;
      }
      if (overlapping) {
        max_rot = std::max(max_rot, rot);
        max_trans = std::max(max_trans, trans);
        max_scale = std::max(max_scale, std::abs(scale));
      }
      std::cout << r.station_i << " " << r.station_j << " " << r.view_type << " " << std::fixed << std::setprecision(3)
                << (o != overlap.end() ? o->second : 0.0) << " " << std::setprecision(4) << rot << " "
                << trans << " " << scale << (ok ? "" : "  WRONG") << "\n";
    }
    std::cout << "overlapping pairs: " << total[1] << " solved"
              << (has_overlap ? " of " + std::to_string(overlap.size()) : std::string(" (no overlap.csv)"))
              << ", "
              << correct[1] << " within " << max_rotation_deg << " deg and " << max_translation_m
              << " m; worst rotation " << max_rot << " deg, translation " << max_trans
              << " m, |scale error| " << max_scale << "\n";
    std::cout << "consecutive station pairs solved: " << consecutive << ", " << consecutive_correct
              << " within the bounds\n";
    std::cout << "non-overlapping pairs solved: " << total[0] << ", of them " << correct[0]
              << " (by chance) within the bounds\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
