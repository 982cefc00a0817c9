// colmap_lidar_eval_validation: the paper's Table I on a dataset with ground
// truth: confusion matrix, recall and precision of RC, TC, GC, SR(0.9),
// SR(0.6), GC+SR(0.9) and GC+SR(0.6); see eval/validation_report.h.
#include <iostream>

#include "tools/cli.h"
#include "eval/validation_report.h"

int main(int argc, char** argv) {
  CLI::App app{"colmap_lidar_eval_validation: how well the validation methods (rotation / "
               "transform cycle checks, LiDAR grid check, success rate) find the wrong "
               "relative motions, against ground truth (the paper's Table I)"};
  colmap_lidar::ValidationReportOptions options;
  app.add_option("--motions_path", options.motions_path, "relative_motions CSV")->required();
  app.add_option("--rig_config", options.rig_config_path,
                 "rig.json with the \"lidar\" extrinsic the grid check uses")->required();
  app.add_option("--lidar_path", options.lidar_path, "folder of <station>.pcd|.ply|.bin")
      ->required();
  app.add_option("--ground_truth_path", options.ground_truth_path,
                 "DATASET/ground_truth (true poses, images.txt)")->required();
  app.add_option("--output_path", options.output_path, "JSON report with a row per motion");
  app.add_option("--database_path", options.database_path,
                 "COLMAP database of the motions: adds the image check (IC, GC+IC, "
                 "GC+IC+SR(0.6))");
  app.add_option("--outlier_rotation_deg", options.labels.max_rotation_deg,
                 "a motion is an outlier beyond this rotation error")->capture_default_str();
  app.add_option("--outlier_translation_m", options.labels.max_translation_m,
                 "or this translation error")->capture_default_str();
  app.add_option("--min_consistency_ratio", options.validation.min_consistency_ratio,
                 "GC: r_c threshold")->capture_default_str();
  app.add_option("--grid_resolution", options.validation.grid.resolution, "GC: cell side, m")
      ->capture_default_str();
  app.add_option("--max_range", options.validation.grid.max_range, "GC: scan range, m; 0 = resolution / tan(angular_resolution_deg), "
                 "where one range-image bin spans one cell (11.5 m at 0.1 m cells)")
      ->capture_default_str();
  app.add_option("--grazing_margin", options.validation.grid.grazing_margin,
                 "GC: free space ends resolution / tan(grazing angle) short of each return "
                 "(1) or one cell short (0, the paper's rule)")->capture_default_str();
  app.add_option("--max_rotation_deg", options.validation.cycle.max_rotation_deg,
                 "cycle checks: a triplet passes below this rotation")->capture_default_str();
  app.add_option("--max_translation_m", options.validation.cycle.max_translation_m,
                 "and this translation")->capture_default_str();
  app.add_option("--relative_translation_tolerance",
                 options.validation.cycle.relative_translation_tolerance,
                 "or this fraction of the triplet's summed translations, where larger; 0 = the "
                 "fixed threshold alone (the paper's)")->capture_default_str();
  auto& image = options.validation.image;
  app.add_option("--image_repeat_compare_stations", image.repeat_compare_stations,
                 "IC: stations (most verified matches first) whose images mark a keypoint "
                 "repeated when they hold two look-alikes of it; 0 = own image only")
      ->capture_default_str();
  app.add_option("--image_max_repeat_angle", image.max_repeat_angle,
                 "IC: look-alikes below this descriptor angle (radians) mark a keypoint "
                 "repeated")->capture_default_str();
  app.add_option("--image_min_distinct_to_repeated", image.min_distinct_to_repeated,
                 "IC: the distinctive keypoints' confirmation rate below this times the "
                 "repeated ones' fails a motion (only_repeated)")->capture_default_str();
  app.add_option("--image_min_repeated_share", image.min_repeated_share,
                 "IC: only_repeated judged where repeated keypoints are at least this share "
                 "of the co-visible ones")->capture_default_str();
  app.add_option("--num_threads", options.validation.num_threads, "threads, -1 = all cores")
      ->capture_default_str();
  if (const auto exit_code = colmap_lidar::ParseCommandLine(app, argc, argv)) {
    return *exit_code;
  }
  return colmap_lidar::RunValidationReport(options, std::cout, std::cerr);
}
