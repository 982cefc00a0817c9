#include "eval/evaluation.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <ostream>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <Eigen/Geometry>

#include "base/atomic_file.h"

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

// Centres whose RMS spread is below this times max(1 m, |centroid|) count
// as one point.
constexpr double kCoincidentTolerance = 1e-9;
// Centres whose spread across their principal line is below this fraction
// of the spread along it count as collinear.
constexpr double kCollinearTolerance = 1e-6;

// c = -R^T t for cam_from_world = [R | t].
Eigen::Vector3d CameraCenter(const Rigid3d& cam_from_world) {
  return -(cam_from_world.rotation.conjugate() * cam_from_world.translation);
}

// Why the centres (one per column) leave the alignment undetermined, or ""
// if they do not. The eigenvalues l1 >= l2 >= l3 of the covariance
// (1/N) sum_i (c_i - mean)(c_i - mean)^T are the squared RMS spreads along
// the principal axes.
std::string CentresDegeneracy(const Eigen::Matrix3Xd& centers, const std::string& which) {
  const Eigen::Vector3d mean = centers.rowwise().mean();
  const Eigen::Matrix3Xd centred = centers.colwise() - mean;
  const Eigen::Matrix3d covariance =
      centred * centred.transpose() / static_cast<double>(centers.cols());
  // Ascending eigenvalues; clamped at 0 against round-off.
  const Eigen::Vector3d eigenvalues =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance, Eigen::EigenvaluesOnly)
          .eigenvalues()
          .cwiseMax(0.0);
  const double spread_1 = std::sqrt(eigenvalues[2]), spread_2 = std::sqrt(eigenvalues[1]);
  if (spread_1 <= kCoincidentTolerance * std::max(1.0, mean.norm())) {
    return "the camera centres of the " + which + " coincide";
  }
  if (spread_2 <= kCollinearTolerance * spread_1) {
    return "the camera centres of the " + which +
           " are collinear (a rotation about their line is free)";
  }
  return "";
}

// The middle value; the mean of the two middle values for an even count.
double Median(std::vector<double> values) {
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  if (values.size() % 2 == 1) return values[mid];
  return 0.5 * (values[mid] + *std::max_element(values.begin(), values.begin() + mid));
}

// A registered image: its record in the model and in the ground truth.
struct Correspondence {
  const Image* model;
  const Image* ground_truth;
};

// Umeyama's alignment of the model centres onto the ground-truth centres
// (Eigen::umeyama returns [s Q | u]) and the errors of every image.
AlignmentEvaluation Align(const std::vector<Correspondence>& images,
                          const Eigen::Matrix3Xd& model_centers,
                          const Eigen::Matrix3Xd& gt_centers, bool with_scale) {
  const Eigen::Matrix4d sim = Eigen::umeyama(model_centers, gt_centers, with_scale);
  const Eigen::Matrix3d scaled_rotation = sim.topLeftCorner<3, 3>();
  AlignmentEvaluation result;
  Sim3d& gt_from_model = result.gt_from_model;
  // det(s Q) = s^3.
  gt_from_model.scale = with_scale ? std::cbrt(scaled_rotation.determinant()) : 1.0;
  gt_from_model.rotation =
      Eigen::Quaterniond(scaled_rotation / gt_from_model.scale).normalized();
  gt_from_model.translation = sim.topRightCorner<3, 1>();
  result.scale_error = std::abs(gt_from_model.scale - 1.0);

  std::vector<double> rotation_errors;
  double sum_squared = 0.0;
  for (size_t i = 0; i < images.size(); ++i) {
    ImageError error;
    error.name = images[i].ground_truth->name;
    error.position_error_m = (gt_from_model * model_centers.col(i) - gt_centers.col(i)).norm();
    // The aligned model's cam_from_world rotation: R_i Q^T.
    const Eigen::Quaterniond aligned_rotation =
        images[i].model->cam_from_world.rotation * gt_from_model.rotation.conjugate();
    error.rotation_error_deg =
        RotationDistanceDeg(images[i].ground_truth->cam_from_world.rotation, aligned_rotation);
    sum_squared += error.position_error_m * error.position_error_m;
    result.ate_max_m = std::max(result.ate_max_m, error.position_error_m);
    result.rotation_max_deg = std::max(result.rotation_max_deg, error.rotation_error_deg);
    rotation_errors.push_back(error.rotation_error_deg);
    result.images.push_back(std::move(error));
  }
  result.ate_rmse_m = std::sqrt(sum_squared / static_cast<double>(images.size()));
  result.rotation_median_deg = Median(std::move(rotation_errors));
  return result;
}

constexpr double kRadToDeg = 180.0 / M_PI;

// The data of the robust alignment: centres and cam_from_world rotations.
struct PoseSets {
  const Eigen::Matrix3Xd& model_centers;
  const std::vector<Eigen::Quaterniond>& model_rotations;
  const Eigen::Matrix3Xd& gt_centers;
  const std::vector<Eigen::Quaterniond>& gt_rotations;
  size_t size() const { return static_cast<size_t>(model_centers.cols()); }
};

// Minimises sum_i |a_i - s Q b_i|^2 + w sum_i |R_gt_i^T R_i - Q|_F^2 over the
// images `subset` (see evaluation.h), by alternating: Q maximises
// <Q, s sum a_i b_i^T + w sum R_gt_i^T R_i> (SVD, det = +1), then s is the
// least-squares scale given Q. Returns false when the model or the
// ground-truth centres of the subset coincide (the scale is undetermined)
// or the scale comes out non-positive.
bool FitSimilarity(const PoseSets& data, const std::vector<size_t>& subset,
                   double rotation_weight, Sim3d* gt_from_model) {
  const size_t n = subset.size();
  if (n == 0) return false;
  Eigen::Vector3d mean_model = Eigen::Vector3d::Zero(), mean_gt = Eigen::Vector3d::Zero();
  for (const size_t i : subset) {
    mean_model += data.model_centers.col(i);
    mean_gt += data.gt_centers.col(i);
  }
  mean_model /= static_cast<double>(n);
  mean_gt /= static_cast<double>(n);
  Eigen::Matrix3d cross = Eigen::Matrix3d::Zero(), rotations = Eigen::Matrix3d::Zero();
  double model_spread = 0, gt_spread = 0;
  for (const size_t i : subset) {
    const Eigen::Vector3d a = data.gt_centers.col(i) - mean_gt;
    const Eigen::Vector3d b = data.model_centers.col(i) - mean_model;
    cross += a * b.transpose();
    model_spread += b.squaredNorm();
    gt_spread += a.squaredNorm();
    rotations += (data.gt_rotations[i].conjugate() * data.model_rotations[i]).toRotationMatrix();
  }
  const double tolerance = kCoincidentTolerance * kCoincidentTolerance * static_cast<double>(n);
  if (model_spread <= tolerance * std::max(1.0, mean_model.squaredNorm()) ||
      gt_spread <= tolerance * std::max(1.0, mean_gt.squaredNorm())) {
    return false;
  }
  // Start from the ratio of the spreads (exact for an exact similarity).
  double scale = std::sqrt(gt_spread / model_spread);
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  for (int iteration = 0; iteration < 20; ++iteration) {
    const Eigen::Matrix3d m = scale * cross + rotation_weight * rotations;
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
    d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
    rotation = svd.matrixU() * d * svd.matrixV().transpose();
    // s = sum a_i . Q b_i / sum |b_i|^2 = <Q, cross> / model_spread; not
    // positive: the centres contradict the orientations, no similarity.
    const double new_scale = rotation.cwiseProduct(cross).sum() / model_spread;
    if (!(new_scale > 0)) return false;
    const bool converged = std::abs(new_scale - scale) <= 1e-15 * scale;
    scale = new_scale;
    if (converged) break;
  }
  gt_from_model->scale = scale;
  gt_from_model->rotation = Eigen::Quaterniond(rotation).normalized();
  gt_from_model->translation = mean_gt - scale * (gt_from_model->rotation * mean_model);
  return true;
}

// Position and rotation error of image i under gt_from_model.
std::pair<double, double> PoseErrors(const PoseSets& data, size_t i, const Sim3d& gt_from_model) {
  const double position =
      (gt_from_model * data.model_centers.col(i) - data.gt_centers.col(i)).norm();
  const double rotation = RotationDistanceDeg(
      data.gt_rotations[i], data.model_rotations[i] * gt_from_model.rotation.conjugate());
  return {position, rotation};
}

// Inliers of a hypothesis and the sum of their squared position errors.
struct Consensus {
  std::vector<size_t> inliers;
  double cost = 0;
  bool BetterThan(const Consensus& other) const {
    return inliers.size() > other.inliers.size() ||
           (inliers.size() == other.inliers.size() && cost < other.cost);
  }
};

Consensus Score(const PoseSets& data, const Sim3d& gt_from_model,
                const RobustAlignmentOptions& options) {
  Consensus consensus;
  for (size_t i = 0; i < data.size(); ++i) {
    const auto [position, rotation] = PoseErrors(data, i, gt_from_model);
    if (position <= options.position_threshold_m && rotation <= options.rotation_threshold_deg) {
      consensus.inliers.push_back(i);
      consensus.cost += position * position;
    }
  }
  return consensus;
}

PoseError ComparePoses(const Rigid3d& estimated, const Rigid3d& truth) {
  PoseError error;
  error.translation_error_m = (estimated.translation - truth.translation).norm();
  error.rotation_error_deg = RotationDistanceDeg(truth.rotation, estimated.rotation);
  return error;
}

// Fills evaluation->rig or evaluation->rig_failure.
void EvaluateRig(const std::optional<RigConfig>& estimated, const std::optional<RigConfig>& truth,
                 ModelEvaluation* evaluation) {
  if (!estimated) {
    evaluation->rig_failure = "no estimated rig config";
    return;
  }
  if (!truth) {
    evaluation->rig_failure = "no ground-truth rig config";
    return;
  }
  const std::string& estimated_ref = estimated->RefCamera().image_prefix;
  const std::string& true_ref = truth->RefCamera().image_prefix;
  if (estimated_ref != true_ref) {
    evaluation->rig_failure = "the reference cameras differ (estimated '" + estimated_ref +
                              "', ground truth '" + true_ref + "')";
    return;
  }
  RigEvaluation rig;
  if (estimated->lidar_from_rig && truth->lidar_from_rig) {
    rig.lidar_from_rig = ComparePoses(*estimated->lidar_from_rig, *truth->lidar_from_rig);
  }
  for (const RigCameraConfig& true_camera : truth->cameras) {
    if (true_camera.ref_sensor) continue;
    for (const RigCameraConfig& camera : estimated->cameras) {
      if (camera.image_prefix != true_camera.image_prefix) continue;
      RigCameraError error;
      error.image_prefix = camera.image_prefix;
      error.cam_from_rig = ComparePoses(camera.cam_from_rig, true_camera.cam_from_rig);
      error.baseline_error_m = std::abs(camera.cam_from_rig.translation.norm() -
                                        true_camera.cam_from_rig.translation.norm());
      rig.cameras.push_back(std::move(error));
    }
  }
  evaluation->rig = std::move(rig);
}

ordered_json Vector3Json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

ordered_json AlignmentJson(const AlignmentEvaluation& a, bool with_scale) {
  const Eigen::Quaterniond& q = a.gt_from_model.rotation;
  ordered_json json = ordered_json::object();
  if (with_scale) {
    json["scale"] = a.gt_from_model.scale;
    json["scale_error"] = a.scale_error;
  }
  json["ate_rmse_m"] = a.ate_rmse_m;
  json["ate_max_m"] = a.ate_max_m;
  json["rotation_median_deg"] = a.rotation_median_deg;
  json["rotation_max_deg"] = a.rotation_max_deg;
  json["gt_from_model"] = {{"scale", a.gt_from_model.scale},
                           {"rotation", {q.w(), q.x(), q.y(), q.z()}},
                           {"translation", Vector3Json(a.gt_from_model.translation)}};
  return json;
}

ordered_json PoseErrorJson(const PoseError& e) {
  return {{"translation_error_m", e.translation_error_m},
          {"rotation_error_deg", e.rotation_error_deg}};
}

}  // namespace

bool EvaluationOptions::Check(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (model_path.empty()) return fail("--model_path is required");
  if (ground_truth_path.empty()) return fail("--ground_truth_path is required");
  return robust.Check(error);
}

bool RobustAlignmentOptions::Check(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (!(position_threshold_m > 0) || !std::isfinite(position_threshold_m)) {
    return fail("--wrong_position_threshold_m must be positive, got " +
                std::to_string(position_threshold_m));
  }
  if (!(rotation_threshold_deg > 0 && rotation_threshold_deg <= 180)) {
    return fail("--wrong_rotation_threshold_deg must be in (0, 180], got " +
                std::to_string(rotation_threshold_deg));
  }
  if (max_hypotheses < 1) {
    return fail("max_hypotheses must be at least 1, got " + std::to_string(max_hypotheses));
  }
  return true;
}

std::optional<RobustAlignmentEvaluation> RobustAlign(
    const std::vector<std::string>& names, const Eigen::Matrix3Xd& model_centers,
    const std::vector<Eigen::Quaterniond>& model_rotations, const Eigen::Matrix3Xd& gt_centers,
    const std::vector<Eigen::Quaterniond>& gt_rotations, const RobustAlignmentOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  const size_t n = names.size();
  if (static_cast<size_t>(model_centers.cols()) != n ||
      static_cast<size_t>(gt_centers.cols()) != n || model_rotations.size() != n ||
      gt_rotations.size() != n) {
    throw std::invalid_argument("RobustAlign: inputs of different sizes");
  }
  if (n < 3) return std::nullopt;
  const PoseSets data{model_centers, model_rotations, gt_centers, gt_rotations};
  const double r = options.rotation_threshold_deg / kRadToDeg;
  const double rotation_weight =
      options.position_threshold_m * options.position_threshold_m / (2 * r * r);

  RobustAlignmentEvaluation result;
  Consensus best;
  Sim3d best_model;
  bool found = false;
  auto try_sample = [&](const std::vector<size_t>& sample) {
    ++result.num_hypotheses;
    for (size_t a = 0; a < sample.size(); ++a) {
      for (size_t b = a + 1; b < sample.size(); ++b) {
        if (sample[a] == sample[b]) return;
      }
    }
    // Collinear samples are fine: the orientations fix the rotation about
    // their line. Coincident ones fail in FitSimilarity.
    Sim3d hypothesis;
    if (!FitSimilarity(data, sample, rotation_weight, &hypothesis)) return;
    Consensus consensus = Score(data, hypothesis, options);
    if (found && !consensus.BetterThan(best)) return;
    // Local optimisation: refit on the inliers while that improves the
    // consensus.
    for (int round = 0; round < 10 && consensus.inliers.size() >= 2; ++round) {
      Sim3d refit;
      if (!FitSimilarity(data, consensus.inliers, rotation_weight, &refit)) break;
      Consensus refit_consensus = Score(data, refit, options);
      if (!refit_consensus.BetterThan(consensus)) break;
      consensus = std::move(refit_consensus);
      hypothesis = refit;
    }
    best = std::move(consensus);
    best_model = hypothesis;
    found = true;
  };
  // All pairs, or max_hypotheses drawn ones; then all triples, or
  // max_hypotheses drawn ones. Plain modulo on the engine's output: the
  // same samples everywhere (std::uniform_int_distribution is
  // implementation-defined).
  std::mt19937 rng(options.seed);
  const double num_pairs = static_cast<double>(n) * (n - 1) / 2.0;
  if (num_pairs <= options.max_hypotheses) {
    for (size_t i = 0; i < n; ++i) {
      for (size_t j = i + 1; j < n; ++j) try_sample({i, j});
    }
  } else {
    for (int h = 0; h < options.max_hypotheses; ++h) {
      const size_t i = rng() % n, j = rng() % n;
      try_sample({i, j});
    }
  }
  const double num_triples = num_pairs * (n - 2) / 3.0;
  if (num_triples <= options.max_hypotheses) {
    for (size_t i = 0; i < n; ++i) {
      for (size_t j = i + 1; j < n; ++j) {
        for (size_t k = j + 1; k < n; ++k) try_sample({i, j, k});
      }
    }
  } else {
    for (int h = 0; h < options.max_hypotheses; ++h) {
      const size_t i = rng() % n, j = rng() % n, k = rng() % n;
      try_sample({i, j, k});
    }
  }
  if (!found) return std::nullopt;
  // The final alignment: refitted on the core of the consensus, the images
  // within half of both thresholds, so that an image near a threshold does
  // not pull the alignment towards itself (and so decide its own fate); it
  // is judged against the alignment of the clearly right ones. Without 3
  // such images: refitted on the consensus (if it has 2 or more).
  std::vector<size_t> core;
  for (const size_t i : best.inliers) {
    const auto [position, rotation] = PoseErrors(data, i, best_model);
    if (position <= 0.5 * options.position_threshold_m &&
        rotation <= 0.5 * options.rotation_threshold_deg) {
      core.push_back(i);
    }
  }
  Sim3d refit;
  if (core.size() >= 3 && FitSimilarity(data, core, rotation_weight, &refit)) {
    best_model = refit;
  } else if (best.inliers.size() >= 2 &&
             FitSimilarity(data, best.inliers, rotation_weight, &refit)) {
    best_model = refit;
  }

  result.gt_from_model = best_model;
  result.position_threshold_m = options.position_threshold_m;
  result.rotation_threshold_deg = options.rotation_threshold_deg;
  std::vector<double> inlier_rotations;
  double sum_squared = 0;
  for (size_t i = 0; i < n; ++i) {
    const auto [position, rotation] = PoseErrors(data, i, best_model);
    ImageError error{names[i], position, rotation};
    const bool wrong =
        position > options.position_threshold_m || rotation > options.rotation_threshold_deg;
    if (wrong) {
      result.wrong_images.push_back(error);
    } else {
      ++result.num_inliers;
      sum_squared += position * position;
      result.inlier_ate_max_m = std::max(result.inlier_ate_max_m, position);
      result.inlier_rotation_max_deg = std::max(result.inlier_rotation_max_deg, rotation);
      inlier_rotations.push_back(rotation);
    }
    result.images.push_back(std::move(error));
    result.wrong.push_back(wrong);
  }
  if (result.num_inliers > 0) {
    result.inlier_ate_rmse_m = std::sqrt(sum_squared / static_cast<double>(result.num_inliers));
    result.inlier_rotation_median_deg = Median(std::move(inlier_rotations));
  }
  std::sort(result.wrong_images.begin(), result.wrong_images.end(),
            [](const ImageError& a, const ImageError& b) { return a.name < b.name; });
  return result;
}

ModelEvaluation EvaluateModel(const SparseModel& model, const SparseModel& ground_truth,
                              const std::optional<RigConfig>& estimated_rig,
                              const std::optional<RigConfig>& true_rig,
                              const RobustAlignmentOptions& robust) {
  std::string options_error;
  if (!robust.Check(&options_error)) throw std::invalid_argument(options_error);
  ModelEvaluation evaluation;
  evaluation.num_ground_truth_images = ground_truth.images.size();
  evaluation.num_model_images = model.images.size();

  std::map<std::string, const Image*> model_by_name, gt_by_name;
  for (const auto& [id, image] : model.images) model_by_name[image.name] = &image;
  for (const auto& [id, image] : ground_truth.images) gt_by_name[image.name] = &image;
  std::vector<Correspondence> registered;
  for (const auto& [name, gt_image] : gt_by_name) {
    const auto found = model_by_name.find(name);
    if (found == model_by_name.end()) {
      evaluation.missing_images.push_back(name);
    } else {
      registered.push_back({found->second, gt_image});
    }
  }
  for (const auto& [name, image] : model_by_name) {
    evaluation.num_images_not_in_ground_truth += gt_by_name.count(name) == 0 ? 1 : 0;
  }
  evaluation.num_registered = registered.size();
  evaluation.registered_fraction =
      ground_truth.images.empty()
          ? 0.0
          : static_cast<double>(registered.size()) / static_cast<double>(ground_truth.images.size());

  EvaluateRig(estimated_rig, true_rig, &evaluation);

  if (registered.size() < 3) {
    evaluation.alignment_failure =
        "alignment undetermined: " + std::to_string(registered.size()) +
        " registered image(s); at least 3 with non-collinear centres are needed";
    return evaluation;
  }
  Eigen::Matrix3Xd model_centers(3, registered.size()), gt_centers(3, registered.size());
  for (size_t i = 0; i < registered.size(); ++i) {
    model_centers.col(i) = CameraCenter(registered[i].model->cam_from_world);
    gt_centers.col(i) = CameraCenter(registered[i].ground_truth->cam_from_world);
  }
  for (const auto& [centers, which] : {std::pair{&gt_centers, "ground truth"},
                                       std::pair{&model_centers, "model"}}) {
    const std::string degeneracy = CentresDegeneracy(*centers, which);
    if (!degeneracy.empty()) {
      evaluation.alignment_failure = "alignment undetermined: " + degeneracy;
      return evaluation;
    }
  }
  evaluation.similarity = Align(registered, model_centers, gt_centers, /*with_scale=*/true);
  evaluation.rigid = Align(registered, model_centers, gt_centers, /*with_scale=*/false);

  std::vector<std::string> names;
  std::vector<Eigen::Quaterniond> model_rotations, gt_rotations;
  for (const Correspondence& c : registered) {
    names.push_back(c.ground_truth->name);
    model_rotations.push_back(c.model->cam_from_world.rotation);
    gt_rotations.push_back(c.ground_truth->cam_from_world.rotation);
  }
  evaluation.robust =
      RobustAlign(names, model_centers, model_rotations, gt_centers, gt_rotations, robust);
  if (!evaluation.robust) {
    evaluation.robust_failure =
        "robust alignment undetermined: no pair or triple of registered images gives a "
        "similarity";
  }
  return evaluation;
}

ordered_json EvaluationToJson(const ModelEvaluation& e) {
  ordered_json json;
  json["num_ground_truth_images"] = e.num_ground_truth_images;
  json["num_model_images"] = e.num_model_images;
  json["num_registered"] = e.num_registered;
  json["registered_fraction"] = e.registered_fraction;
  json["missing_images"] = e.missing_images;
  json["num_images_not_in_ground_truth"] = e.num_images_not_in_ground_truth;
  json["alignment_determined"] = e.similarity.has_value();
  if (e.similarity) {
    json["similarity"] = AlignmentJson(*e.similarity, /*with_scale=*/true);
    json["rigid"] = AlignmentJson(*e.rigid, /*with_scale=*/false);
    ordered_json images = ordered_json::array();
    for (size_t i = 0; i < e.similarity->images.size(); ++i) {
      const ImageError& sim = e.similarity->images[i];
      const ImageError& rigid = e.rigid->images[i];
      ordered_json image = {{"name", sim.name},
                            {"similarity_position_error_m", sim.position_error_m},
                            {"similarity_rotation_error_deg", sim.rotation_error_deg},
                            {"rigid_position_error_m", rigid.position_error_m},
                            {"rigid_rotation_error_deg", rigid.rotation_error_deg}};
      if (e.robust) {
        image["robust_position_error_m"] = e.robust->images[i].position_error_m;
        image["robust_rotation_error_deg"] = e.robust->images[i].rotation_error_deg;
        image["wrong"] = static_cast<bool>(e.robust->wrong[i]);
      }
      images.push_back(std::move(image));
    }
    json["images"] = images;
  } else {
    json["alignment_failure"] = e.alignment_failure;
  }
  // Wrong registrations: null when the robust alignment is undetermined.
  if (e.robust) {
    const RobustAlignmentEvaluation& r = *e.robust;
    json["num_wrong_registrations"] = r.NumWrong();
    json["wrong_position_threshold_m"] = r.position_threshold_m;
    json["wrong_rotation_threshold_deg"] = r.rotation_threshold_deg;
    ordered_json wrong_names = ordered_json::array();
    ordered_json wrong_images = ordered_json::array();
    for (const ImageError& w : r.wrong_images) {
      wrong_names.push_back(w.name);
      wrong_images.push_back({{"name", w.name},
                              {"position_error_m", w.position_error_m},
                              {"rotation_error_deg", w.rotation_error_deg}});
    }
    json["wrong_registrations"] = wrong_names;
    const Eigen::Quaterniond& q = r.gt_from_model.rotation;
    json["robust"] = {{"num_hypotheses", r.num_hypotheses},
                      {"num_inliers", r.num_inliers},
                      {"scale", r.gt_from_model.scale},
                      {"inlier_ate_rmse_m", r.inlier_ate_rmse_m},
                      {"inlier_ate_max_m", r.inlier_ate_max_m},
                      {"inlier_rotation_median_deg", r.inlier_rotation_median_deg},
                      {"inlier_rotation_max_deg", r.inlier_rotation_max_deg},
                      {"gt_from_model",
                       {{"scale", r.gt_from_model.scale},
                        {"rotation", {q.w(), q.x(), q.y(), q.z()}},
                        {"translation", Vector3Json(r.gt_from_model.translation)}}},
                      {"wrong_images", wrong_images}};
  } else {
    json["num_wrong_registrations"] = nullptr;
    json["robust"] = nullptr;
    json["robust_failure"] = e.robust_failure.empty() ? e.alignment_failure : e.robust_failure;
  }
  if (e.rig) {
    ordered_json rig;
    rig["lidar_from_rig"] =
        e.rig->lidar_from_rig ? PoseErrorJson(*e.rig->lidar_from_rig) : ordered_json(nullptr);
    ordered_json cameras = ordered_json::array();
    for (const RigCameraError& camera : e.rig->cameras) {
      ordered_json c = {{"image_prefix", camera.image_prefix}};
      c.update(PoseErrorJson(camera.cam_from_rig));
      c["baseline_error_m"] = camera.baseline_error_m;
      cameras.push_back(c);
    }
    rig["cam_from_rig"] = cameras;
    json["rig"] = rig;
  } else {
    json["rig"] = nullptr;
    json["rig_failure"] = e.rig_failure;
  }
  return json;
}

std::string EvaluationTable(const ModelEvaluation& e) {
  std::ostringstream s;
  s << std::fixed;
  auto row = [&s](const std::string& label) -> std::ostream& {
    return s << "  " << std::left << std::setw(26) << label << std::right;
  };
  s << "Model evaluation against ground truth\n";
  row("ground-truth images") << e.num_ground_truth_images << "\n";
  row("model images") << e.num_model_images << "\n";
  row("registered") << e.num_registered << " (" << std::setprecision(1)
                    << 100.0 * e.registered_fraction << " %)\n";
  row("missing from model") << e.missing_images.size();
  constexpr size_t kMaxNamesShown = 5;
  for (size_t i = 0; i < e.missing_images.size() && i < kMaxNamesShown; ++i) {
    s << (i == 0 ? ": " : ", ") << e.missing_images[i];
  }
  s << (e.missing_images.size() > kMaxNamesShown ? ", ...\n" : "\n");
  row("not in ground truth") << e.num_images_not_in_ground_truth << "\n\n";

  if (e.similarity) {
    s << "  " << std::left << std::setw(12) << "alignment" << std::right << std::setw(14)
      << "ATE RMSE [m]" << std::setw(14) << "ATE max [m]" << std::setw(18)
      << "rot median [deg]" << std::setw(15) << "rot max [deg]" << "\n";
    for (const auto& [name, a] : {std::pair{"similarity", &*e.similarity},
                                  std::pair{"rigid", &*e.rigid}}) {
      s << "  " << std::left << std::setw(12) << name << std::right << std::setprecision(6)
        << std::setw(14) << a->ate_rmse_m << std::setw(14) << a->ate_max_m
        << std::setprecision(4) << std::setw(18) << a->rotation_median_deg << std::setw(15)
        << a->rotation_max_deg << "\n";
    }
    s << std::setprecision(7);
    row("scale s (model -> GT)") << e.similarity->gt_from_model.scale << "\n";
    row("scale error |s - 1|") << e.similarity->scale_error << "\n";
  } else {
    s << "  " << e.alignment_failure << "\n";
  }
  s << "\n";
  if (e.robust) {
    const RobustAlignmentEvaluation& r = *e.robust;
    s << std::setprecision(3);
    s << "  wrong registrations (robust alignment; position > " << r.position_threshold_m
      << " m or rotation > " << r.rotation_threshold_deg << " deg)\n";
    row("wrong registrations") << r.NumWrong() << " of " << e.num_registered << "\n";
    row("agreeing (inliers)") << r.num_inliers << "\n";
    s << std::setprecision(6);
    row("inlier ATE RMSE [m]") << r.inlier_ate_rmse_m << "\n";
    row("inlier ATE max [m]") << r.inlier_ate_max_m << "\n";
    s << std::setprecision(4);
    row("inlier rot median [deg]") << r.inlier_rotation_median_deg << "\n";
    row("inlier rot max [deg]") << r.inlier_rotation_max_deg << "\n";
    s << std::setprecision(7);
    row("robust scale") << r.gt_from_model.scale << "\n";
    for (const ImageError& w : r.wrong_images) {
      s << "    wrong: " << w.name << std::setprecision(3) << "  position error "
        << w.position_error_m << " m, rotation error " << w.rotation_error_deg << " deg\n";
    }
  } else if (e.similarity) {
    s << "  " << e.robust_failure << "\n";
  }
  if (e.robust || e.similarity) s << "\n";

  if (e.rig) {
    s << "  " << std::left << std::setw(20) << "rig" << std::right << std::setw(17)
      << "translation [m]" << std::setw(16) << "rotation [deg]" << std::setw(14)
      << "baseline [m]" << "\n";
    auto pose_row = [&s](const std::string& label, const PoseError& error) -> std::ostream& {
      return s << "  " << std::left << std::setw(20) << label << std::right
               << std::setprecision(6) << std::setw(17) << error.translation_error_m
               << std::setprecision(4) << std::setw(16) << error.rotation_error_deg;
    };
    if (e.rig->lidar_from_rig) {
      pose_row("lidar_from_rig", *e.rig->lidar_from_rig) << "\n";
    } else {
      s << "  " << std::left << std::setw(20) << "lidar_from_rig" << std::right
        << "not in both rigs\n";
    }
    for (const RigCameraError& camera : e.rig->cameras) {
      pose_row(camera.image_prefix + " cam_from_rig", camera.cam_from_rig)
          << std::setprecision(6) << std::setw(14) << camera.baseline_error_m << "\n";
    }
  } else {
    s << "  rig not evaluated: " << e.rig_failure << "\n";
  }
  return s.str();
}

MultiModelEvaluation SummarizeModels(std::vector<NamedModelEvaluation> models,
                                     const SparseModel& ground_truth) {
  MultiModelEvaluation summary;
  summary.num_ground_truth_images = ground_truth.images.size();
  std::set<std::string> gt_names, registered_anywhere;
  for (const auto& [id, image] : ground_truth.images) gt_names.insert(image.name);
  for (const NamedModelEvaluation& m : models) {
    const ModelEvaluation& e = m.evaluation;
    summary.num_registered += e.num_registered;
    if (e.robust) {
      summary.num_wrong_registrations += e.robust->NumWrong();
    } else {
      summary.num_registered_unevaluated += e.num_registered;
    }
    const std::set<std::string> missing(e.missing_images.begin(), e.missing_images.end());
    for (const std::string& name : gt_names) {
      if (missing.count(name) == 0) registered_anywhere.insert(name);
    }
  }
  summary.num_distinct_registered = registered_anywhere.size();
  for (const std::string& name : gt_names) {
    if (registered_anywhere.count(name) == 0) summary.missing_images.push_back(name);
  }
  summary.models = std::move(models);
  return summary;
}

ordered_json MultiModelEvaluationToJson(const MultiModelEvaluation& e) {
  ordered_json json;
  json["num_models"] = e.models.size();
  json["num_ground_truth_images"] = e.num_ground_truth_images;
  json["num_registered"] = e.num_registered;
  json["num_distinct_registered"] = e.num_distinct_registered;
  json["num_wrong_registrations"] = e.num_wrong_registrations;
  json["num_registered_unevaluated"] = e.num_registered_unevaluated;
  json["missing_images"] = e.missing_images;
  ordered_json models = ordered_json::array();
  for (const NamedModelEvaluation& m : e.models) {
    ordered_json model = {{"name", m.name},
                          {"model_path", m.path},
                          {"estimated_rig_path", m.estimated_rig_path.empty()
                                                     ? ordered_json(nullptr)
                                                     : ordered_json(m.estimated_rig_path)}};
    model.update(EvaluationToJson(m.evaluation));
    models.push_back(std::move(model));
  }
  json["models"] = models;
  return json;
}

std::string MultiModelEvaluationTable(const MultiModelEvaluation& e) {
  std::ostringstream s;
  for (const NamedModelEvaluation& m : e.models) {
    s << "=== model " << m.name << " (" << m.path << ")\n" << EvaluationTable(m.evaluation) << "\n";
  }
  auto row = [&s](const std::string& label) -> std::ostream& {
    return s << "  " << std::left << std::setw(26) << label << std::right;
  };
  s << "=== all " << e.models.size() << " model(s)\n";
  row("ground-truth images") << e.num_ground_truth_images << "\n";
  row("registered (sum)") << e.num_registered << "\n";
  row("registered (distinct)") << e.num_distinct_registered << "\n";
  row("wrong registrations") << e.num_wrong_registrations << "\n";
  row("unevaluated (small model)") << e.num_registered_unevaluated << "\n";
  row("in no model") << e.missing_images.size() << "\n";
  return s.str();
}

std::vector<std::string> NumberedModelFolders(const std::string& path) {
  auto holds_model = [](const fs::path& folder) {
    return fs::exists(folder / "cameras.bin") || fs::exists(folder / "cameras.txt");
  };
  std::error_code ec;
  if (!fs::is_directory(path, ec) || holds_model(path)) return {};
  std::vector<std::pair<unsigned long long, std::string>> numbered;
  for (const fs::directory_entry& entry : fs::directory_iterator(path, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name.size() > 18 ||
        !std::all_of(name.begin(), name.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      continue;
    }
    if (entry.is_directory(ec) && holds_model(entry.path())) {
      numbered.emplace_back(std::stoull(name), entry.path().string());
    }
  }
  std::sort(numbered.begin(), numbered.end());
  std::vector<std::string> folders;
  for (const auto& [number, folder] : numbered) folders.push_back(folder);
  return folders;
}

int RunEvaluation(const EvaluationOptions& options, std::ostream& out, std::ostream& err) {
  std::string error;
  if (!options.Check(&error)) {
    err << "error: " << error << "\n";
    return 2;
  }
  // MODEL's estimated rig: --rig_config, else MODEL/rig.json if it exists.
  auto rig_path_of = [&options](const std::string& model_path) {
    if (!options.rig_config_path.empty()) return options.rig_config_path;
    const std::string model_rig = (fs::path(model_path) / "rig.json").string();
    return fs::exists(model_rig) ? model_rig : std::string();
  };
  try {
    const std::vector<std::string> folders = NumberedModelFolders(options.model_path);
    if (!folders.empty()) {
      std::vector<SparseModel> models;
      for (const std::string& folder : folders) models.push_back(ReadSparseModel(folder));
      const SparseModel ground_truth = ReadSparseModel(options.ground_truth_path);
      const std::string true_rig_path =
          (fs::path(options.ground_truth_path) / "rig.json").string();
      std::optional<RigConfig> true_rig;
      if (fs::exists(true_rig_path)) true_rig = ReadRigConfig(true_rig_path);
      std::vector<NamedModelEvaluation> evaluations;
      for (size_t i = 0; i < folders.size(); ++i) {
        NamedModelEvaluation named;
        named.name = fs::path(folders[i]).filename().string();
        named.path = folders[i];
        named.estimated_rig_path = rig_path_of(folders[i]);
        std::optional<RigConfig> estimated_rig;
        if (!named.estimated_rig_path.empty()) {
          estimated_rig = ReadRigConfig(named.estimated_rig_path);
        }
        named.evaluation =
            EvaluateModel(models[i], ground_truth, estimated_rig, true_rig, options.robust);
        evaluations.push_back(std::move(named));
      }
      const MultiModelEvaluation summary = SummarizeModels(std::move(evaluations), ground_truth);
      out << MultiModelEvaluationTable(summary);
      if (!options.output_path.empty()) {
        ordered_json json = {{"model_path", options.model_path},
                             {"ground_truth_path", options.ground_truth_path},
                             {"true_rig_path", true_rig ? ordered_json(true_rig_path)
                                                        : ordered_json(nullptr)},
                             {"multi_model", true}};
        json.update(MultiModelEvaluationToJson(summary));
        WriteFileAtomically(options.output_path, "the evaluation report",
                            [&](std::ostream& out) { out << json.dump(2) << "\n"; });
        out << "\n  report written to " << options.output_path << "\n";
      }
      return 0;
    }

    const SparseModel model = ReadSparseModel(options.model_path);
    const SparseModel ground_truth = ReadSparseModel(options.ground_truth_path);
    const std::string true_rig_path = (fs::path(options.ground_truth_path) / "rig.json").string();
    const std::string rig_path = rig_path_of(options.model_path);
    std::optional<RigConfig> estimated_rig, true_rig;
    if (!rig_path.empty()) estimated_rig = ReadRigConfig(rig_path);
    if (fs::exists(true_rig_path)) true_rig = ReadRigConfig(true_rig_path);

    const ModelEvaluation evaluation =
        EvaluateModel(model, ground_truth, estimated_rig, true_rig, options.robust);
    out << EvaluationTable(evaluation);
    if (!options.output_path.empty()) {
      ordered_json json = {{"model_path", options.model_path},
                           {"ground_truth_path", options.ground_truth_path},
                           {"estimated_rig_path", rig_path.empty() ? ordered_json(nullptr)
                                                                   : ordered_json(rig_path)},
                           {"true_rig_path", true_rig ? ordered_json(true_rig_path)
                                                      : ordered_json(nullptr)}};
      json.update(EvaluationToJson(evaluation));
      WriteFileAtomically(options.output_path, "the evaluation report",
                            [&](std::ostream& out) { out << json.dump(2) << "\n"; });
      out << "\n  report written to " << options.output_path << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace colmap_lidar
