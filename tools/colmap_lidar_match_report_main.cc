// colmap_lidar_match_report: what COLMAP's matching found on a dataset with
// ground truth (eval/match_report.h).
#include <filesystem>
#include <fstream>
#include <iostream>

#include "base/atomic_file.h"
#include "tools/cli.h"
#include "eval/match_report.h"

int main(int argc, char** argv) {
  CLI::App app{"colmap_lidar_match_report: features per image, inliers per station pair and "
               "verified pairs between stations that do not overlap"};
  std::string database_path, ground_truth_path, output_path;
  app.add_option("--database_path", database_path, "COLMAP database after matching")
      ->required();
  app.add_option("--ground_truth_path", ground_truth_path, "DATASET/ground_truth")->required();
  app.add_option("--output_path", output_path, "optional JSON file");
  if (const auto exit_code = colmap_lidar::ParseCommandLine(app, argc, argv)) {
    return *exit_code;
  }
  try {
    const colmap_lidar::MatchReport report =
        colmap_lidar::ComputeMatchReport(database_path, ground_truth_path);
    colmap_lidar::PrintMatchReport(report, std::cout);
    if (!output_path.empty()) {
      colmap_lidar::WriteFileAtomically(
          output_path, "the match report",
          [&](std::ostream& out) { out << colmap_lidar::MatchReportToJson(report).dump(2) << "\n"; },
          {database_path});
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
