// The paper's Table I: how well each validation method finds the wrong
// relative motions, against ground-truth labels (colmap_lidar_eval_validation).
//
// A motion left_j_from_left_i is an outlier when it differs from the true
// one by more than max_rotation_deg (angle of R_true^T R_est) or
// max_translation_m (|t_est - t_true|). Methods (sfm/pair_validation.h,
// sfm/cycle_check.h):
//   RC          rotation cycle check as OpenMVG: a motion is rejected when
//               none of its triplets passes (success rate 0)
//   TC          the same with rotation and translation
//   GC          the grid check, r_c > min_consistency_ratio both ways
//   SR(x)       transform cycle check with success-rate threshold x
//   GC+SR(x)    GC, then SR(x) on the motions GC keeps
// Motions in no triplet are kept by every cycle check; motions whose scans
// are unusable are kept by GC. "Positive" is "rejected as an outlier": the
// confusion matrix is [TN, FP; FN, TP] as in the paper (rows: true inliers,
// true outliers; columns: kept, rejected), recall = TP / (TP + FN),
// precision = TP / (TP + FP).
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sfm/pair_validation.h"

namespace colmap_lidar {

struct MotionLabelOptions {
  double max_rotation_deg = 2.0;
  double max_translation_m = 0.1;
};

struct MotionError {
  double rotation_deg = 0;
  double translation_m = 0;
  bool outlier = false;
};

MotionError CompareWithTruth(const Rigid3d& estimate, const Rigid3d& truth,
                             const MotionLabelOptions& options);

struct ConfusionMatrix {
  int true_negatives = 0;   // inliers kept
  int false_positives = 0;  // inliers rejected
  int false_negatives = 0;  // outliers kept
  int true_positives = 0;   // outliers rejected
  // NaN where the denominator is 0.
  double Recall() const;
  double Precision() const;
};

ConfusionMatrix Confuse(const std::vector<bool>& outlier, const std::vector<bool>& rejected);

struct ValidationMethod {
  std::string name;  // "RC", "GC+SR(0.6)", ...
  ConfusionMatrix confusion;
  std::vector<bool> rejected;  // per motion
};

// The seven methods of Table I on `motions` with labels `outlier`. The grid
// ratios come from `grid_check` (ValidateStationPairs with the grid check
// only, same order as `motions`); the cycle checks use `cycle` (mode and
// success rate are set per method).
std::vector<ValidationMethod> CompareValidationMethods(
    const std::vector<MotionEdge>& motions, const std::vector<bool>& outlier,
    const std::vector<PairValidation>& grid_check, const CycleCheckOptions& cycle,
    bool with_image_check = false);

// Markdown: | method | confusion matrix | recall | precision |.
std::string ValidationTable(const std::vector<ValidationMethod>& methods);
nlohmann::ordered_json ValidationMethodsToJson(const std::vector<ValidationMethod>& methods);

struct ValidationReportOptions {
  std::string motions_path;       // relative_motions CSV
  std::string rig_config_path;    // rig.json with "lidar" (the extrinsic the check uses)
  std::string lidar_path;         // folder of <station>.pcd|.ply|.bin
  std::string ground_truth_path;  // DATASET/ground_truth (images.txt with left/<station>.*)
  std::string output_path;        // JSON report; empty: none
  // COLMAP database of the motions (keypoints, descriptors): adds the image
  // check's rows (IC, GC+IC, GC+IC+SR(0.6)); empty: none.
  std::string database_path;
  MotionLabelOptions labels;
  PairValidationOptions validation;  // grid options, r_c threshold, cycle thresholds, threads
};

// The program: reads the inputs, labels every motion, runs the methods,
// prints the table (and writes the JSON with per-motion rows). Returns 0, 1
// for unreadable input (message naming the file on `err`), 2 for bad options.
int RunValidationReport(const ValidationReportOptions& options, std::ostream& out,
                        std::ostream& err);

}  // namespace colmap_lidar
