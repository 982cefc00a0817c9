// colmap_lidar_eval: compares a COLMAP sparse model (ours or `colmap
// mapper`'s) with the ground truth of a dataset; see eval/evaluation.h.
#include <iostream>

#include "tools/cli.h"
#include "eval/evaluation.h"

int main(int argc, char** argv) {
  CLI::App app{"colmap_lidar_eval: registration, trajectory (ATE after similarity "
               "and rigid alignment), rotation and scale errors of a COLMAP sparse "
               "model against ground truth, wrong registrations after a robust "
               "alignment, and the rig calibration error"};
  colmap_lidar::EvaluationOptions options;
  app.add_option("--model_path", options.model_path,
                 "COLMAP sparse model folder (binary or text), or a folder of numbered "
                 "models (colmap mapper's output: 0/, 1/, ...), each evaluated, with totals")
      ->required();
  app.add_option("--ground_truth_path", options.ground_truth_path,
                 "DATASET/ground_truth: COLMAP text model of the true poses and rig.json")
      ->required();
  app.add_option("--rig_config", options.rig_config_path,
                 "estimated rig config JSON (default: MODEL/rig.json if it exists)");
  app.add_option("--output_path", options.output_path, "JSON report to write");
  app.add_option("--wrong_position_threshold_m", options.robust.position_threshold_m,
                 "a registered image is wrong when, after the robust alignment, its "
                 "position error exceeds this (ground-truth units, metres)")
      ->capture_default_str();
  app.add_option("--wrong_rotation_threshold_deg", options.robust.rotation_threshold_deg,
                 "... or its rotation error exceeds this (degrees)")
      ->capture_default_str();
  if (const auto exit_code = colmap_lidar::ParseCommandLine(app, argc, argv)) {
    return *exit_code;
  }
  return colmap_lidar::RunEvaluation(options, std::cout, std::cerr);
}
