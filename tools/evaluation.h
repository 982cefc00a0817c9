// colmap_lidar_eval: the accuracy of a COLMAP sparse model against ground
// truth.
//
// The model is any COLMAP sparse model (ours or `colmap mapper`'s, binary or
// text). The ground-truth folder (DATASET/ground_truth) holds
//   - a COLMAP text model of the true pose of every image (cameras.txt,
//     images.txt, an empty points3D.txt), and
//   - rig.json, the true calibration (rig_config.h, with the "lidar" object).
// Images are matched by name.
//
// Metrics. The centre of an image with cam_from_world = [R | t] is
// c = -R^T t. Over the registered images (model images whose name is in the
// ground truth) the model is aligned onto the ground truth twice, by Umeyama's
// least squares on the centres:
//   similarity  min_{s,Q,u} sum_i |c_gt_i - (s Q c_i + u)|^2,
//   rigid       the same with s = 1.
// For each alignment gt_from_model = (s, Q, u) and each registered image i:
//   position error  e_i = |s Q c_i + u - c_gt_i|   (metres, ground-truth units)
//   rotation error  a_i = angle(R_gt_i^T R_i Q^T)  (degrees): R_i Q^T is the
//                   cam_from_world rotation of the aligned model.
// ATE RMSE = sqrt(mean e_i^2), ATE max = max e_i; rotation median and max of
// a_i. The similarity's scale s (model -> ground truth) is 1 for a metric
// model; scale_error = |s - 1|.
// The alignment needs at least 3 registered images whose centres are neither
// coincident nor collinear, in the model and in the ground truth (otherwise a
// rotation about the line of the centres is free); without them the result
// says why and carries only the registration counts.
//
// Rig metrics compare an estimated rig config with the true one (same
// reference camera): lidar_from_rig (when both rigs have "lidar") and
// cam_from_rig of every non-reference camera found in both (by image_prefix):
//   translation error |t_est - t_true| (metres), rotation error
//   angle(R_true^T R_est) (degrees), and for cameras the baseline error
//   | |t_est| - |t_true| |.
#pragma once

#include <cstddef>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "colmap_ext/rigid3.h"
#include "colmap_ext/sparse_model.h"
#include "stereo_rig/rig_config.h"

namespace colmap_lidar {

struct EvaluationOptions {
  std::string model_path;         // COLMAP sparse model folder (binary or text)
  std::string ground_truth_path;  // DATASET/ground_truth: text model + rig.json
  // Estimated rig config. Empty: MODEL/rig.json if that file exists (where
  // colmap_lidar_mapper writes its refined rig), else no rig evaluation.
  std::string rig_config_path;
  std::string output_path;  // JSON report; empty: none
  bool Check(std::string* error) const;
};

// Errors of one registered image after an alignment.
struct ImageError {
  std::string name;
  double position_error_m = 0.0;
  double rotation_error_deg = 0.0;
};

struct AlignmentEvaluation {
  Sim3d gt_from_model;       // scale 1 for the rigid alignment
  double scale_error = 0.0;  // |s - 1|
  double ate_rmse_m = 0.0;
  double ate_max_m = 0.0;
  double rotation_median_deg = 0.0;
  double rotation_max_deg = 0.0;
  std::vector<ImageError> images;  // the registered images, by name
};

struct PoseError {
  double translation_error_m = 0.0;  // |t_est - t_true|
  double rotation_error_deg = 0.0;   // angle(R_true^T R_est)
};

struct RigCameraError {
  std::string image_prefix;
  PoseError cam_from_rig;
  double baseline_error_m = 0.0;  // | |t_est| - |t_true| |
};

struct RigEvaluation {
  std::optional<PoseError> lidar_from_rig;  // when both rigs have "lidar"
  std::vector<RigCameraError> cameras;      // non-reference cameras in both rigs
};

struct ModelEvaluation {
  size_t num_ground_truth_images = 0;
  size_t num_model_images = 0;
  size_t num_registered = 0;         // model images whose name is in the GT
  double registered_fraction = 0.0;  // num_registered / num_ground_truth_images
  std::vector<std::string> missing_images;  // GT names not in the model, sorted
  size_t num_images_not_in_ground_truth = 0;

  // Both set, or neither with alignment_failure saying why.
  std::optional<AlignmentEvaluation> similarity;
  std::optional<AlignmentEvaluation> rigid;
  std::string alignment_failure;

  // Set, or rig_failure says why not.
  std::optional<RigEvaluation> rig;
  std::string rig_failure;
};

// Compares `model` with `ground_truth` (see the top of this file). The rig
// part needs both rigs; their reference cameras must have the same
// image_prefix. Degenerate input (too few registered images, collinear
// centres, a rig missing) gives a result that says why a metric is missing;
// only a rig config without reference camera throws (std::runtime_error).
ModelEvaluation EvaluateModel(const SparseModel& model, const SparseModel& ground_truth,
                              const std::optional<RigConfig>& estimated_rig,
                              const std::optional<RigConfig>& true_rig);

nlohmann::ordered_json EvaluationToJson(const ModelEvaluation& evaluation);
// Human-readable summary, one metric per line.
std::string EvaluationTable(const ModelEvaluation& evaluation);

// The program: reads the model, the ground-truth model, GROUND_TRUTH/rig.json
// (when it exists) and the estimated rig (rig_config_path, else
// MODEL/rig.json when it exists), prints the table to `out` and, if
// output_path is set, writes the JSON report (EvaluationToJson plus the input
// paths) atomically: OUTPUT.tmp, then renamed.
// Returns 0 on success (also when the result reports an undetermined
// alignment), 1 if an input cannot be read or the report cannot be written
// ("error: <message naming the file>" on `err`), 2 for bad options.
int RunEvaluation(const EvaluationOptions& options, std::ostream& out, std::ostream& err);

}  // namespace colmap_lidar
