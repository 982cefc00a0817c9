#include "tools/evaluation.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <ostream>
#include <sstream>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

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

// Writes `text` to path + ".tmp" and renames it onto `path`.
void WriteFileAtomically(const std::string& path, const std::string& text) {
  const fs::path target(path);
  if (target.has_parent_path()) fs::create_directories(target.parent_path());
  const std::string temp = path + ".tmp";
  {
    std::ofstream out(temp, std::ios::binary);
    out << text;
    out.close();
    if (!out) {
      std::error_code ignored;
      fs::remove(temp, ignored);
      throw std::runtime_error(temp + ": cannot write the evaluation report");
    }
  }
  std::error_code ec;
  fs::rename(temp, target, ec);
  if (ec) {
    fs::remove(temp, ec);
    throw std::runtime_error(path + ": cannot write the evaluation report");
  }
}

}  // namespace

bool EvaluationOptions::Check(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (model_path.empty()) return fail("--model_path is required");
  if (ground_truth_path.empty()) return fail("--ground_truth_path is required");
  return true;
}

ModelEvaluation EvaluateModel(const SparseModel& model, const SparseModel& ground_truth,
                              const std::optional<RigConfig>& estimated_rig,
                              const std::optional<RigConfig>& true_rig) {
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
      images.push_back({{"name", sim.name},
                        {"similarity_position_error_m", sim.position_error_m},
                        {"similarity_rotation_error_deg", sim.rotation_error_deg},
                        {"rigid_position_error_m", rigid.position_error_m},
                        {"rigid_rotation_error_deg", rigid.rotation_error_deg}});
    }
    json["images"] = images;
  } else {
    json["alignment_failure"] = e.alignment_failure;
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

int RunEvaluation(const EvaluationOptions& options, std::ostream& out, std::ostream& err) {
  std::string error;
  if (!options.Check(&error)) {
    err << "error: " << error << "\n";
    return 2;
  }
  try {
    const SparseModel model = ReadSparseModel(options.model_path);
    const SparseModel ground_truth = ReadSparseModel(options.ground_truth_path);
    const std::string true_rig_path = (fs::path(options.ground_truth_path) / "rig.json").string();
    std::string rig_path = options.rig_config_path;
    if (rig_path.empty()) {
      const std::string model_rig = (fs::path(options.model_path) / "rig.json").string();
      if (fs::exists(model_rig)) rig_path = model_rig;
    }
    std::optional<RigConfig> estimated_rig, true_rig;
    if (!rig_path.empty()) estimated_rig = ReadRigConfig(rig_path);
    if (fs::exists(true_rig_path)) true_rig = ReadRigConfig(true_rig_path);

    const ModelEvaluation evaluation = EvaluateModel(model, ground_truth, estimated_rig, true_rig);
    out << EvaluationTable(evaluation);
    if (!options.output_path.empty()) {
      ordered_json json = {{"model_path", options.model_path},
                           {"ground_truth_path", options.ground_truth_path},
                           {"estimated_rig_path", rig_path.empty() ? ordered_json(nullptr)
                                                                   : ordered_json(rig_path)},
                           {"true_rig_path", true_rig ? ordered_json(true_rig_path)
                                                      : ordered_json(nullptr)}};
      json.update(EvaluationToJson(evaluation));
      WriteFileAtomically(options.output_path, json.dump(2) + "\n");
      out << "\n  report written to " << options.output_path << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace colmap_lidar
