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
// Wrong registrations. A model with gross misregistrations (COLMAP folding a
// corridor onto itself at a repeated sign, an image placed at another
// instance of a sign) corrupts the least-squares alignments above: they
// spread the error of a few images over all. The robust alignment is the
// similarity that agrees with the largest set of registered images:
//   - hypotheses from samples of 2 and of 3 registered images (2 are
//     minimal: their centres give scale and direction, their orientations
//     the rotation about it): every pair when there are at most
//     max_hypotheses of them, else max_hypotheses pairs drawn by
//     std::mt19937(seed) (deterministic); the same for triples;
//   - a hypothesis, and every refit, minimises over (s, Q, u)
//       sum_i |a_i - s Q b_i|^2 + w sum_i |R_gt_i^T R_i - Q|_F^2
//     (a_i, b_i the ground-truth and model centres minus their centroids,
//     u from the centroids), i.e. Umeyama on the centres plus the
//     orientations, which fix the rotation about the line of the centres
//     when they are nearly collinear (a corridor). |.|_F^2 is about
//     2 angle^2, and w = p^2 / (2 r^2) weighs a rotation error at the
//     rotation threshold r (radians) like a position error at the position
//     threshold p;
//   - an image agrees (is an inlier) when its position error <= p and its
//     rotation error <= r under the hypothesis; the best hypothesis has the
//     most inliers (ties: smaller sum of their squared position errors);
//     it is refitted on its inliers while that improves its consensus;
//   - the final robust alignment is refitted on the core of the best
//     consensus, its images within p / 2 and r / 2 (on the whole consensus
//     if the core has fewer than 3 images and the consensus at least 2), so
//     that an image near a threshold does not pull the alignment towards
//     itself: it is judged against the alignment of the clearly right
//     images.
// A registered image is *wrong* when, under the final robust alignment, its
// position error exceeds p or its rotation error exceeds r (equality counts
// as right). Errors as above (position in ground-truth units after scaling
// the model, rotation angle(R_gt_i^T R_i Q^T)).
// Default thresholds: p = 0.25 m, a quarter of the generator's station
// spacing (1 m for loop and corridor, 2.2 m for sparse; repeated signs are at
// least 4 stations apart): an image registered at a neighbouring station or
// at another instance of a sign is off by >= 1 m, while COLMAP's correct
// registrations on the generated scenes are off by centimetres (20-station
// corridor: 44 mm RMSE, 75 mm max after the robust alignment), so that they
// stay within the core (p / 2) too; r = 5 degrees, against 0.45 degrees
// median and 1.5 degrees max for those registrations and tens of degrees for
// an image turned around (images folded along a corridor keep their
// orientation and are caught by their position). On generated corridors
// that COLMAP folds at the signs (misregistrations 3.7 to 16 m off), the
// count is the same for any p from 0.25 to 1 m and r from 5 to 15 degrees.
//
// Rig metrics compare an estimated rig config with the true one (same
// reference camera): lidar_from_rig (when both rigs have "lidar") and
// cam_from_rig of every non-reference camera found in both (by image_prefix):
//   translation error |t_est - t_true| (metres), rotation error
//   angle(R_true^T R_est) (degrees), and for cameras the baseline error
//   | |t_est| - |t_true| |.
#pragma once

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "base/rigid3.h"
#include "colmap_ext/sparse_model.h"
#include "colmap_ext/rig_config.h"

namespace colmap_lidar {

// The robust alignment and the wrong-registration thresholds (see the top).
struct RobustAlignmentOptions {
  double position_threshold_m = 0.25;  // p: ground-truth units (metres)
  double rotation_threshold_deg = 5.0;  // r
  int max_hypotheses = 20000;           // per sample size: all pairs (triples) if at most this many
  uint32_t seed = 1;                    // for drawn triples
  bool Check(std::string* error) const;
};

struct EvaluationOptions {
  std::string model_path;         // COLMAP sparse model folder (binary or text)
  std::string ground_truth_path;  // DATASET/ground_truth: text model + rig.json
  // Estimated rig config. Empty: MODEL/rig.json if that file exists (where
  // colmap_lidar_mapper writes its refined rig), else no rig evaluation.
  std::string rig_config_path;
  std::string output_path;  // JSON report; empty: none
  RobustAlignmentOptions robust;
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

// The robust alignment (see the top) and the wrong registrations under it.
struct RobustAlignmentEvaluation {
  Sim3d gt_from_model;
  double position_threshold_m = 0.0;
  double rotation_threshold_deg = 0.0;
  size_t num_hypotheses = 0;  // pairs and triples tried (degenerate ones included)
  size_t num_inliers = 0;     // registered images within both thresholds
  // Over the inliers: ATE RMSE and max, rotation median and max.
  double inlier_ate_rmse_m = 0.0;
  double inlier_ate_max_m = 0.0;
  double inlier_rotation_median_deg = 0.0;
  double inlier_rotation_max_deg = 0.0;
  std::vector<ImageError> images;  // every registered image, in the order of `similarity`
  std::vector<bool> wrong;         // per entry of `images`
  std::vector<ImageError> wrong_images;  // the wrong ones, by name
  size_t NumWrong() const { return wrong_images.size(); }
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
  // Set with `similarity` unless no sample of images gives a similarity
  // (robust_failure says so).
  std::optional<RobustAlignmentEvaluation> robust;
  std::string robust_failure;

  // Set, or rig_failure says why not.
  std::optional<RigEvaluation> rig;
  std::string rig_failure;
};

// Compares `model` with `ground_truth` (see the top of this file). The rig
// part needs both rigs; their reference cameras must have the same
// image_prefix. Degenerate input (too few registered images, collinear
// centres, a rig missing) gives a result that says why a metric is missing;
// only a rig config without reference camera throws (std::runtime_error).
// `robust` must pass Check() (std::invalid_argument otherwise).
ModelEvaluation EvaluateModel(const SparseModel& model, const SparseModel& ground_truth,
                              const std::optional<RigConfig>& estimated_rig,
                              const std::optional<RigConfig>& true_rig,
                              const RobustAlignmentOptions& robust = {});

// The robust alignment alone (see the top): model centres and rotations
// (cam_from_world) against the ground truth's, column / entry i being the
// same image; names label the errors. Null when fewer than 3 images or
// no sample gives a similarity (coincident centres in the model or in the
// ground truth, or centres contradicting the orientations).
std::optional<RobustAlignmentEvaluation> RobustAlign(
    const std::vector<std::string>& names, const Eigen::Matrix3Xd& model_centers,
    const std::vector<Eigen::Quaterniond>& model_rotations, const Eigen::Matrix3Xd& gt_centers,
    const std::vector<Eigen::Quaterniond>& gt_rotations, const RobustAlignmentOptions& options);

// JSON report: the fields below, in this order; the robust part adds
// num_wrong_registrations, wrong_position_threshold_m,
// wrong_rotation_threshold_deg, wrong_registrations (names), "robust" and
// per image robust_position_error_m, robust_rotation_error_deg, wrong.
nlohmann::ordered_json EvaluationToJson(const ModelEvaluation& evaluation);
// Human-readable summary, one metric per line.
std::string EvaluationTable(const ModelEvaluation& evaluation);

// A folder of models as `colmap mapper` writes them (sparse/0, sparse/1,
// ...): each evaluated on its own (its own alignments), and the totals.
struct NamedModelEvaluation {
  std::string name;  // subfolder name ("0", "1", ...)
  std::string path;
  std::string estimated_rig_path;  // empty: none
  ModelEvaluation evaluation;
};
struct MultiModelEvaluation {
  std::vector<NamedModelEvaluation> models;  // by numeric name
  size_t num_ground_truth_images = 0;
  // Sums over the models (an image registered in two models counts twice).
  size_t num_registered = 0;
  size_t num_wrong_registrations = 0;  // over the models with a robust alignment
  // Registered images of models without robust alignment (fewer than 3
  // images or degenerate): neither right nor wrong.
  size_t num_registered_unevaluated = 0;
  size_t num_distinct_registered = 0;  // ground-truth images in at least one model
  std::vector<std::string> missing_images;  // ground-truth images in no model, sorted
};
// The totals over `models` (evaluated against `ground_truth`).
MultiModelEvaluation SummarizeModels(std::vector<NamedModelEvaluation> models,
                                     const SparseModel& ground_truth);
nlohmann::ordered_json MultiModelEvaluationToJson(const MultiModelEvaluation& evaluation);
std::string MultiModelEvaluationTable(const MultiModelEvaluation& evaluation);

// The numbered subfolders of `path` ("0", "1", ...; digits only) that hold a
// COLMAP model (cameras.bin or cameras.txt), in numeric order; empty when
// `path` itself holds a model or has none.
std::vector<std::string> NumberedModelFolders(const std::string& path);

// The program: reads the model, the ground-truth model, GROUND_TRUTH/rig.json
// (when it exists) and the estimated rig (rig_config_path, else
// MODEL/rig.json when it exists), prints the table to `out` and, if
// output_path is set, writes the JSON report (EvaluationToJson plus the input
// paths) atomically: OUTPUT.tmp, then renamed.
// When model_path holds no model itself but numbered subfolders with models
// (`colmap mapper`'s output folder), each is evaluated (its estimated rig:
// rig_config_path, else its own rig.json) and the report is
// {model_path, ground_truth_path, true_rig_path, multi_model: true, totals
// (MultiModelEvaluationToJson), models: [{name, model_path,
// estimated_rig_path, EvaluationToJson...}]}; the table lists each model
// and then the totals.
// Returns 0 on success (also when the result reports an undetermined
// alignment), 1 if an input cannot be read or the report cannot be written
// ("error: <message naming the file>" on `err`), 2 for bad options.
int RunEvaluation(const EvaluationOptions& options, std::ostream& out, std::ostream& err);

}  // namespace colmap_lidar
