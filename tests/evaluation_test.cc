// colmap_lidar_eval (eval/evaluation.h): metrics on models with known
// errors, degenerate inputs, the program's files and exit codes, and a model
// made by the real `colmap mapper` (skipped where `colmap` is absent).
#include "eval/evaluation.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include "base/rigid3.h"
#include "colmap_ext/sparse_model.h"
#include "colmap_ext/rig_config.h"
#include "tests/test_support.h"
#include "datasets/demo_images.h"

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

constexpr double kDegToRad = M_PI / 180.0;

Eigen::Vector3d Center(const Image& image) {
  return -(image.cam_from_world.rotation.conjugate() * image.cam_from_world.translation);
}

// cam_from_world with rotation R and centre c: t = -R c.
Rigid3d PoseFromCenter(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& center) {
  return Rigid3d(rotation, -(rotation * center));
}

Eigen::Quaterniond AxisAngle(double angle_deg, const Eigen::Vector3d& axis) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle_deg * kDegToRad, axis.normalized()));
}

// Offset of the grid centre from the world origin.
const Eigen::Vector3d kGridCenter(1.0, -0.5, 4.0);
// Index of the image at the centre of the grid (also the centroid).
constexpr uint32_t kCentreImage = 13;

// 27 images with centres on a 3 x 3 x 3 grid (spacing 0.6, 0.4, 0.3 m)
// around kGridCenter and seeded random orientations; named img_00.png ...
SparseModel GridGroundTruth() {
  SparseModel model;
  Camera camera = Camera::FromFocalLength(CameraModelId::kPinhole, 500, 640, 480);
  camera.camera_id = 1;
  model.cameras[1] = camera;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  uint32_t index = 0;
  for (int x = -1; x <= 1; ++x) {
    for (int y = -1; y <= 1; ++y) {
      for (int z = -1; z <= 1; ++z, ++index) {
        Image image;
        image.image_id = index + 1;
        image.camera_id = 1;
        char name[16];
        std::snprintf(name, sizeof(name), "img_%02u.png", index);
        image.name = name;
        const Eigen::Vector3d center = kGridCenter + Eigen::Vector3d(0.6 * x, 0.4 * y, 0.3 * z);
        const Eigen::Quaterniond rotation =
            AxisAngle(30 * u(rng), Eigen::Vector3d(u(rng), u(rng), u(rng)));
        image.cam_from_world = PoseFromCenter(rotation, center);
        model.images[image.image_id] = image;
      }
    }
  }
  return model;
}

// The ground truth seen in another world frame: world_model = model_from_gt *
// world_gt, so c_model = s Q c + u and R_model = R Q^T.
SparseModel Transformed(const SparseModel& ground_truth, const Sim3d& model_from_gt) {
  SparseModel model = ground_truth;
  for (auto& [id, image] : model.images) {
    image.cam_from_world =
        PoseFromCenter(image.cam_from_world.rotation * model_from_gt.rotation.conjugate(),
                       model_from_gt * Center(image));
  }
  return model;
}

TEST(Evaluation, GroundTruthAgainstItselfHasZeroError) {
  const SparseModel gt = GridGroundTruth();
  const ModelEvaluation e = EvaluateModel(gt, gt, std::nullopt, std::nullopt);
  EXPECT_EQ(e.num_ground_truth_images, 27u);
  EXPECT_EQ(e.num_model_images, 27u);
  EXPECT_EQ(e.num_registered, 27u);
  EXPECT_EQ(e.registered_fraction, 1.0);
  EXPECT_TRUE(e.missing_images.empty());
  EXPECT_EQ(e.num_images_not_in_ground_truth, 0u);
  ASSERT_TRUE(e.similarity.has_value()) << e.alignment_failure;
  ASSERT_TRUE(e.rigid.has_value());
  for (const AlignmentEvaluation* a : {&*e.similarity, &*e.rigid}) {
    EXPECT_LT(a->ate_rmse_m, /*max_ate_m=*/1e-12);
    EXPECT_LT(a->ate_max_m, /*max_ate_m=*/1e-12);
    EXPECT_LT(a->rotation_median_deg, /*max_rotation_deg=*/1e-9);
    EXPECT_LT(a->rotation_max_deg, /*max_rotation_deg=*/1e-9);
    EXPECT_EQ(a->images.size(), 27u);
  }
  EXPECT_LT(e.similarity->scale_error, /*max_scale_error=*/1e-12);
  EXPECT_EQ(e.rigid->gt_from_model.scale, 1.0);
  EXPECT_FALSE(e.rig.has_value());
  EXPECT_EQ(e.rig_failure, "no estimated rig config");
}

// A model that is the ground truth in another frame, 2.5 times larger: the
// similarity takes it back exactly (s = 1 / 2.5); the rigid alignment
// cannot. Rigid, closed form: centred model centres are 2.5 Q p_i (p_i the
// centred true centres), the rigid rotation is Q^T and the residual of image
// i is (2.5 - 1) p_i.
TEST(Evaluation, SimilarityTransformedModelAlignsExactly) {
  const SparseModel gt = GridGroundTruth();
  Sim3d model_from_gt;
  model_from_gt.scale = 2.5;
  model_from_gt.rotation = AxisAngle(40, Eigen::Vector3d(1, -2, 0.5));
  model_from_gt.translation = Eigen::Vector3d(1, -2, 3);
  const ModelEvaluation e = EvaluateModel(Transformed(gt, model_from_gt), gt, {}, {});
  ASSERT_TRUE(e.similarity.has_value()) << e.alignment_failure;

  EXPECT_LT(e.similarity->ate_rmse_m, /*max_ate_m=*/1e-12);
  EXPECT_LT(e.similarity->ate_max_m, /*max_ate_m=*/1e-12);
  EXPECT_LT(e.similarity->rotation_max_deg, /*max_rotation_deg=*/1e-9);
  EXPECT_NEAR(e.similarity->gt_from_model.scale, 1 / 2.5, /*max_scale_error=*/1e-12);
  EXPECT_NEAR(e.similarity->scale_error, 0.6, /*max_scale_error=*/1e-12);
  EXPECT_LT(RotationDistanceDeg(e.similarity->gt_from_model.rotation,
                                model_from_gt.rotation.conjugate()),
            /*max_rotation_deg=*/1e-9);

  double sum_squared = 0, max_norm = 0;
  for (const auto& [id, image] : gt.images) {
    const double norm = (Center(image) - kGridCenter).norm();
    sum_squared += norm * norm;
    max_norm = std::max(max_norm, norm);
  }
  const double rms_norm = std::sqrt(sum_squared / 27);
  EXPECT_NEAR(e.rigid->ate_rmse_m, 1.5 * rms_norm, /*max_ate_error_m=*/1e-12);
  EXPECT_NEAR(e.rigid->ate_max_m, 1.5 * max_norm, /*max_ate_error_m=*/1e-12);
  EXPECT_GT(e.rigid->ate_rmse_m, 0.5);
  EXPECT_LT(e.rigid->rotation_max_deg, /*max_rotation_deg=*/1e-9);
}

// The centre image (at the centroid of a point-symmetric grid) displaced by
// d, |d| = 0.1 m. In closed form: the cross-covariance of the centred centres
// is unchanged (symmetric, so the rotation is the identity) and the model
// centroid moves by d / N. Rigid residuals: |d| (N - 1) / N for the displaced
// image, |d| / N for the N - 1 others, hence
//   max = |d| (N - 1) / N,   RMSE = |d| sqrt(N - 1) / N  (~ |d| / sqrt(N)).
// Similarity scale: s = var_gt / var_model with var_model = var_gt +
// |d|^2 (N - 1) / N^2 (var = mean squared distance to the centroid).
TEST(Evaluation, DisplacedCameraGivesClosedFormErrors) {
  const SparseModel gt = GridGroundTruth();
  SparseModel model = gt;
  Image& displaced = model.images.at(kCentreImage + 1);
  ASSERT_LT((Center(displaced) - kGridCenter).norm(), 1e-15);
  const Eigen::Vector3d d = 0.1 * Eigen::Vector3d(0.6, -0.3, 0.8).normalized();
  displaced.cam_from_world =
      PoseFromCenter(displaced.cam_from_world.rotation, Center(displaced) + d);

  const ModelEvaluation e = EvaluateModel(model, gt, {}, {});
  ASSERT_TRUE(e.rigid.has_value()) << e.alignment_failure;
  const double n = 27;
  EXPECT_NEAR(e.rigid->ate_max_m, 0.1 * (n - 1) / n, /*max_ate_error_m=*/1e-12);
  EXPECT_NEAR(e.rigid->ate_rmse_m, 0.1 * std::sqrt(n - 1) / n, /*max_ate_error_m=*/1e-12);
  EXPECT_NEAR(e.rigid->ate_rmse_m, 0.1 / std::sqrt(n), /*max_ate_error_m=*/1e-3);
  EXPECT_EQ(e.rigid->images[kCentreImage].name, displaced.name);
  EXPECT_NEAR(e.rigid->images[kCentreImage].position_error_m, e.rigid->ate_max_m, 1e-15);
  EXPECT_LT(e.rigid->rotation_max_deg, /*max_rotation_deg=*/1e-9);

  double var_gt = 0;
  for (const auto& [id, image] : gt.images) var_gt += (Center(image) - kGridCenter).squaredNorm();
  var_gt /= n;
  const double var_model = var_gt + 0.01 * (n - 1) / (n * n);
  EXPECT_NEAR(e.similarity->gt_from_model.scale, var_gt / var_model, /*max_scale_error=*/1e-12);
  EXPECT_LT(e.similarity->ate_rmse_m, e.rigid->ate_rmse_m);
}

TEST(Evaluation, RotatedImageGivesItsAngle) {
  const SparseModel gt = GridGroundTruth();
  SparseModel model = gt;
  Image& rotated = model.images.at(5);
  const Eigen::Vector3d center = Center(rotated);
  rotated.cam_from_world = PoseFromCenter(
      rotated.cam_from_world.rotation * AxisAngle(2.0, Eigen::Vector3d(0.3, 1, -0.2)), center);

  const ModelEvaluation e = EvaluateModel(model, gt, {}, {});
  ASSERT_TRUE(e.similarity.has_value()) << e.alignment_failure;
  for (const AlignmentEvaluation* a : {&*e.similarity, &*e.rigid}) {
    EXPECT_NEAR(a->rotation_max_deg, 2.0, /*max_rotation_error_deg=*/1e-9);
    EXPECT_LT(a->rotation_median_deg, /*max_rotation_deg=*/1e-9);
    EXPECT_LT(a->ate_max_m, /*max_ate_m=*/1e-12);
  }
}

TEST(Evaluation, MissingImagesAreListed) {
  const SparseModel gt = GridGroundTruth();
  SparseModel model = gt;
  for (const uint32_t id : {3u, 10u, 20u}) model.images.erase(id);
  Image extra = model.images.at(1);
  extra.image_id = 100;
  extra.name = "other/extra.png";
  model.images[extra.image_id] = extra;

  const ModelEvaluation e = EvaluateModel(model, gt, {}, {});
  EXPECT_EQ(e.num_registered, 24u);
  EXPECT_EQ(e.num_model_images, 25u);
  EXPECT_NEAR(e.registered_fraction, 24.0 / 27.0, 1e-15);
  EXPECT_EQ(e.missing_images, (std::vector<std::string>{"img_02.png", "img_09.png", "img_19.png"}));
  EXPECT_EQ(e.num_images_not_in_ground_truth, 1u);
  ASSERT_TRUE(e.similarity.has_value()) << e.alignment_failure;
  EXPECT_EQ(e.similarity->images.size(), 24u);
  EXPECT_LT(e.similarity->ate_max_m, /*max_ate_m=*/1e-12);

  const nlohmann::ordered_json json = EvaluationToJson(e);
  EXPECT_EQ(json["missing_images"].size(), 3u);
  EXPECT_EQ(json["missing_images"][0], "img_02.png");
  EXPECT_EQ(json["num_images_not_in_ground_truth"], 1);
  EXPECT_EQ(json["images"].size(), 24u);
  EXPECT_NE(EvaluationTable(e).find("missing from model        3: img_02.png, img_09.png"),
            std::string::npos)
      << EvaluationTable(e);
}

// A model of the first centers.size() grid images, moved to `centers`.
SparseModel SubsetWithCenters(const std::vector<Eigen::Vector3d>& centers) {
  const SparseModel gt = GridGroundTruth();
  SparseModel model;
  model.cameras = gt.cameras;
  for (uint32_t i = 0; i < centers.size(); ++i) {
    Image image = gt.images.at(i + 1);
    image.cam_from_world = PoseFromCenter(image.cam_from_world.rotation, centers[i]);
    model.images[image.image_id] = image;
  }
  return model;
}

void ExpectUndetermined(const ModelEvaluation& e, const std::string& reason) {
  EXPECT_FALSE(e.similarity.has_value());
  EXPECT_FALSE(e.rigid.has_value());
  EXPECT_NE(e.alignment_failure.find("alignment undetermined"), std::string::npos)
      << e.alignment_failure;
  EXPECT_NE(e.alignment_failure.find(reason), std::string::npos) << e.alignment_failure;
  const nlohmann::ordered_json json = EvaluationToJson(e);
  EXPECT_EQ(json["alignment_determined"], false);
  EXPECT_EQ(json["alignment_failure"], e.alignment_failure);
  EXPECT_FALSE(json.contains("similarity"));
  EXPECT_NE(EvaluationTable(e).find(e.alignment_failure), std::string::npos);
  EXPECT_FALSE(e.robust.has_value());
  EXPECT_TRUE(json["num_wrong_registrations"].is_null());
}

TEST(Evaluation, TooFewRegisteredImagesLeaveAlignmentUndetermined) {
  const SparseModel gt = GridGroundTruth();
  const ModelEvaluation one = EvaluateModel(SubsetWithCenters({{0, 0, 0}}), gt, {}, {});
  EXPECT_EQ(one.num_registered, 1u);
  EXPECT_EQ(one.missing_images.size(), 26u);
  ExpectUndetermined(one, "1 registered image(s)");

  const ModelEvaluation two =
      EvaluateModel(SubsetWithCenters({{0, 0, 0}, {1, 0, 0}}), gt, {}, {});
  EXPECT_EQ(two.num_registered, 2u);
  ExpectUndetermined(two, "2 registered image(s)");

  const ModelEvaluation empty = EvaluateModel(SparseModel{}, gt, {}, {});
  EXPECT_EQ(empty.num_registered, 0u);
  EXPECT_EQ(empty.registered_fraction, 0.0);
  EXPECT_EQ(empty.missing_images.size(), 27u);
  ExpectUndetermined(empty, "0 registered image(s)");

  const ModelEvaluation no_ground_truth = EvaluateModel(gt, SparseModel{}, {}, {});
  EXPECT_EQ(no_ground_truth.registered_fraction, 0.0);
  EXPECT_EQ(no_ground_truth.num_images_not_in_ground_truth, 27u);
  ExpectUndetermined(no_ground_truth, "0 registered image(s)");
}

TEST(Evaluation, CollinearOrCoincidentCentresLeaveAlignmentUndetermined) {
  const SparseModel gt = GridGroundTruth();
  ExpectUndetermined(
      EvaluateModel(SubsetWithCenters({{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {-3, -3, -3}}), gt, {}, {}),
      "camera centres of the model are collinear");
  ExpectUndetermined(
      EvaluateModel(SubsetWithCenters({{1, 2, 3}, {1, 2, 3}, {1, 2, 3}, {1, 2, 3}}), gt, {}, {}),
      "camera centres of the model coincide");
  // Images 1..3 of the grid differ only in z: the true centres are collinear.
  const SparseModel model = SubsetWithCenters({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
  ExpectUndetermined(EvaluateModel(model, gt, {}, {}),
                     "camera centres of the ground truth are collinear");
}

// ---------------------------------------------------------------------------
// Wrong registrations (robust alignment).

RigConfig TrueRig();  // below

// A corridor as the generator makes it: stations 1 m apart along x, the
// left camera facing the wall (+y) with jittered position and orientation,
// the right camera 0.4 m to its right (+x); names left/000000.png, ...,
// right/000000.png, ... Centres nearly collinear, as on a real corridor.
SparseModel CorridorGroundTruth(int num_stations) {
  SparseModel model;
  for (const uint32_t id : {1u, 2u}) {
    Camera camera = Camera::FromFocalLength(CameraModelId::kPinhole, 500, 640, 480);
    camera.camera_id = id;
    model.cameras[id] = camera;
  }
  Eigen::Matrix3d facing_wall;  // rows: camera x (right), y (down), z (forward) in the world
  facing_wall << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  const Eigen::Quaterniond base(facing_wall);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  uint32_t id = 1;
  for (int k = 0; k < num_stations; ++k) {
    const Eigen::Vector3d left_center(k * 1.0, 0.15 * u(rng), 1.5 + 0.1 * u(rng));
    const Eigen::Quaterniond rotation =
        (AxisAngle(3 * u(rng), Eigen::Vector3d::UnitX()) *
         AxisAngle(4 * u(rng), Eigen::Vector3d::UnitY()) * base)
            .normalized();
    for (const bool right : {false, true}) {
      Image image;
      image.image_id = id++;
      image.camera_id = right ? 2 : 1;
      char name[32];
      std::snprintf(name, sizeof(name), "%s/%06d.png", right ? "right" : "left", k);
      image.name = name;
      // The right camera 0.4 m along the left camera's x axis.
      const Eigen::Vector3d center =
          left_center + (right ? 0.4 : 0.0) * (rotation.conjugate() * Eigen::Vector3d::UnitX());
      image.cam_from_world = PoseFromCenter(rotation, center);
      model.images[image.image_id] = image;
    }
  }
  return model;
}

const Image& ImageNamed(const SparseModel& model, const std::string& name) {
  for (const auto& [id, image] : model.images) {
    if (image.name == name) return image;
  }
  throw std::runtime_error("no image " + name);
}
Image& ImageNamed(SparseModel& model, const std::string& name) {
  return const_cast<Image&>(ImageNamed(static_cast<const SparseModel&>(model), name));
}

// The similarity under which the corridor tests see their model.
Sim3d CorridorModelFromGt() {
  Sim3d model_from_gt;
  model_from_gt.scale = 0.37;  // COLMAP's arbitrary scale
  model_from_gt.rotation = AxisAngle(110, Eigen::Vector3d(0.2, -1, 0.4));
  model_from_gt.translation = Eigen::Vector3d(-3, 0.5, 7);
  return model_from_gt;
}

// gt_from_model equals the inverse of model_from_gt.
void ExpectRecovers(const Sim3d& gt_from_model, const Sim3d& model_from_gt, double tolerance) {
  EXPECT_NEAR(gt_from_model.scale * model_from_gt.scale, 1.0, tolerance);
  EXPECT_LT(RotationDistanceDeg(gt_from_model.rotation, model_from_gt.rotation.conjugate()),
            tolerance);
  // gt_from_model maps the model images of gt points back onto them.
  for (const Eigen::Vector3d& point :
       {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(10, 1, 2), Eigen::Vector3d(-4, 3, -1)}) {
    EXPECT_LT((gt_from_model * (model_from_gt * point) - point).norm(), tolerance);
  }
}

TEST(WrongRegistrations, PerfectModelHasNone) {
  for (const SparseModel& gt : {GridGroundTruth(), CorridorGroundTruth(20)}) {
    const Sim3d model_from_gt = CorridorModelFromGt();
    const ModelEvaluation e = EvaluateModel(Transformed(gt, model_from_gt), gt, {}, {});
    ASSERT_TRUE(e.robust.has_value()) << e.robust_failure;
    EXPECT_EQ(e.robust->NumWrong(), 0u);
    EXPECT_EQ(e.robust->num_inliers, gt.images.size());
    EXPECT_TRUE(e.robust->wrong_images.empty());
    EXPECT_LT(e.robust->inlier_ate_max_m, /*max_ate_m=*/1e-9);
    EXPECT_LT(e.robust->inlier_rotation_max_deg, /*max_rotation_deg=*/1e-7);
    ExpectRecovers(e.robust->gt_from_model, model_from_gt, 1e-9);
    EXPECT_EQ(e.robust->position_threshold_m, 0.25);
    EXPECT_EQ(e.robust->rotation_threshold_deg, 5.0);
    const nlohmann::ordered_json json = EvaluationToJson(e);
    EXPECT_EQ(json["num_wrong_registrations"], 0);
    EXPECT_TRUE(json["wrong_registrations"].empty());
    EXPECT_EQ(json["images"][0]["wrong"], false);
  }
}

// COLMAP folding the corridor onto itself at a repeated sign: the images of
// the last 5 stations (10 images) placed, with their true orientation, onto
// the mirror image of their station in the first half (x -> 19 - x: station
// 15 onto station 4, ..., 19 onto 0), metres away from the truth. Exactly
// those 10 are wrong, and the robust alignment is the true similarity,
// while the least-squares similarity is corrupted: it puts right images off
// by more than the threshold too.
TEST(WrongRegistrations, CorridorFoldedOntoItsFirstHalfCountsTheFoldedImages) {
  const SparseModel gt = CorridorGroundTruth(20);
  SparseModel folded_gt = gt;  // the folded model, still in the ground-truth frame
  std::vector<std::string> folded_names;
  for (auto& [id, image] : folded_gt.images) {
    const int station = std::stoi(image.name.substr(image.name.find('/') + 1, 6));
    if (station < 15) continue;
    Eigen::Vector3d center = Center(image);
    center.x() = 19.0 - center.x();
    image.cam_from_world = PoseFromCenter(image.cam_from_world.rotation, center);
    folded_names.push_back(image.name);
  }
  std::sort(folded_names.begin(), folded_names.end());
  ASSERT_EQ(folded_names.size(), 10u);
  const Sim3d model_from_gt = CorridorModelFromGt();
  const ModelEvaluation e = EvaluateModel(Transformed(folded_gt, model_from_gt), gt, {}, {});
  ASSERT_TRUE(e.robust.has_value()) << e.robust_failure;
  EXPECT_EQ(e.num_registered, 40u);
  EXPECT_EQ(e.robust->NumWrong(), 10u);
  EXPECT_EQ(e.robust->num_inliers, 30u);
  std::vector<std::string> wrong_names;
  for (const ImageError& w : e.robust->wrong_images) {
    wrong_names.push_back(w.name);
    // Station k folded onto 19 - k: off by |2 x - 19| >= 11 m - jitter.
    EXPECT_GT(w.position_error_m, 10.0) << w.name;
    EXPECT_LT(w.rotation_error_deg, 1e-7) << w.name;
  }
  EXPECT_EQ(wrong_names, folded_names);
  ExpectRecovers(e.robust->gt_from_model, model_from_gt, 1e-9);
  EXPECT_LT(e.robust->inlier_ate_max_m, 1e-9);

  // Least squares is dragged by the folded images.
  ASSERT_TRUE(e.similarity.has_value());
  size_t right_but_off = 0;
  for (size_t i = 0; i < e.similarity->images.size(); ++i) {
    if (!e.robust->wrong[i] && e.similarity->images[i].position_error_m > 0.25) ++right_but_off;
  }
  EXPECT_GT(right_but_off, 10u);

  const nlohmann::ordered_json json = EvaluationToJson(e);
  EXPECT_EQ(json["num_wrong_registrations"], 10);
  EXPECT_EQ(json["wrong_position_threshold_m"], 0.25);
  EXPECT_EQ(json["wrong_rotation_threshold_deg"], 5.0);
  EXPECT_EQ(json["wrong_registrations"].get<std::vector<std::string>>(), folded_names);
  EXPECT_EQ(json["robust"]["num_inliers"], 30);
  EXPECT_EQ(json["robust"]["wrong_images"].size(), 10u);
  // The existing fields are still there, with their meaning.
  EXPECT_EQ(json["num_registered"], 40);
  EXPECT_EQ(json["images"].size(), 40u);
  EXPECT_TRUE(json["images"][0].contains("similarity_position_error_m"));
  size_t flagged = 0;
  for (const auto& image : json["images"]) flagged += image["wrong"].get<bool>() ? 1 : 0;
  EXPECT_EQ(flagged, 10u);
  const std::string table = EvaluationTable(e);
  EXPECT_NE(table.find("wrong registrations       10 of 40"), std::string::npos) << table;
  EXPECT_NE(table.find("wrong: left/000015.png"), std::string::npos) << table;
  EXPECT_NE(table.find("position > 0.250 m or rotation > 5.000 deg"), std::string::npos) << table;
}

// Images registered at another instance of a repeated sign: the left image
// of stations 3, 11 and 14 each placed at the pose of the station 4 (or 8)
// stations away, as a PnP on the sign's points would put them: 3 wrong, the
// rest right, the similarity recovered.
TEST(WrongRegistrations, ImagesPlacedAtAnotherSignInstanceAreWrong) {
  const SparseModel gt = CorridorGroundTruth(20);
  SparseModel misplaced = gt;
  const std::vector<std::pair<std::string, std::string>> moves = {
      {"left/000003.png", "left/000007.png"},
      {"left/000011.png", "left/000019.png"},
      {"left/000014.png", "left/000010.png"}};
  for (const auto& [image, onto] : moves) {
    ImageNamed(misplaced, image).cam_from_world = ImageNamed(gt, onto).cam_from_world;
  }
  const Sim3d model_from_gt = CorridorModelFromGt();
  const ModelEvaluation e = EvaluateModel(Transformed(misplaced, model_from_gt), gt, {}, {});
  ASSERT_TRUE(e.robust.has_value()) << e.robust_failure;
  ASSERT_EQ(e.robust->NumWrong(), 3u);
  EXPECT_EQ(e.robust->wrong_images[0].name, "left/000003.png");
  EXPECT_EQ(e.robust->wrong_images[1].name, "left/000011.png");
  EXPECT_EQ(e.robust->wrong_images[2].name, "left/000014.png");
  for (size_t i = 0; i < moves.size(); ++i) {
    const double true_offset =
        (Center(ImageNamed(gt, moves[i].first)) - Center(ImageNamed(gt, moves[i].second))).norm();
    EXPECT_NEAR(e.robust->wrong_images[i].position_error_m, true_offset, 1e-9);
  }
  ExpectRecovers(e.robust->gt_from_model, model_from_gt, 1e-9);
}

// More pairs and triples than max_hypotheses: drawn with the fixed seed.
// 60 stations (120 images, 7140 pairs, 280840 triples), the right images of
// 12 stations moved 3 m along the corridor: exactly 12 wrong, the same
// result on every run.
TEST(WrongRegistrations, DrawnHypothesesOnLongCorridorAreDeterministic) {
  const SparseModel gt = CorridorGroundTruth(60);
  SparseModel model = gt;
  std::vector<std::string> moved;
  for (int k = 2; k < 60; k += 5) {
    char name[32];
    std::snprintf(name, sizeof(name), "right/%06d.png", k);
    Image& image = ImageNamed(model, name);
    image.cam_from_world =
        PoseFromCenter(image.cam_from_world.rotation, Center(image) + Eigen::Vector3d(3, 0, 0));
    moved.push_back(name);
  }
  ASSERT_EQ(moved.size(), 12u);
  const Sim3d model_from_gt = CorridorModelFromGt();
  const SparseModel transformed = Transformed(model, model_from_gt);
  RobustAlignmentOptions options;
  options.max_hypotheses = 500;
  const ModelEvaluation e = EvaluateModel(transformed, gt, {}, {}, options);
  ASSERT_TRUE(e.robust.has_value()) << e.robust_failure;
  EXPECT_EQ(e.robust->num_hypotheses, 500u + 500u);  // pairs + triples
  ASSERT_EQ(e.robust->NumWrong(), 12u);
  for (size_t i = 0; i < moved.size(); ++i) {
    EXPECT_EQ(e.robust->wrong_images[i].name, moved[i]);
    EXPECT_NEAR(e.robust->wrong_images[i].position_error_m, 3.0, 1e-9);
  }
  ExpectRecovers(e.robust->gt_from_model, model_from_gt, 1e-9);
  const ModelEvaluation again = EvaluateModel(transformed, gt, {}, {}, options);
  ASSERT_TRUE(again.robust.has_value());
  EXPECT_EQ(again.robust->gt_from_model.scale, e.robust->gt_from_model.scale);
  EXPECT_EQ(again.robust->gt_from_model.translation, e.robust->gt_from_model.translation);
  EXPECT_EQ(again.robust->gt_from_model.rotation.coeffs(),
            e.robust->gt_from_model.rotation.coeffs());
}

// The centre image of the grid displaced by just under / just over the
// position threshold, and another image turned by just under / just over
// the rotation threshold, for the defaults and for other thresholds. The
// image near a threshold is outside the consensus core (half the
// thresholds), so the alignment is exact and its error is the perturbation
// itself: equality is right, a micrometre (or microdegree) more is wrong.
TEST(WrongRegistrations, ThresholdsAreRespectedAtTheBoundary) {
  const SparseModel gt = GridGroundTruth();
  const Sim3d model_from_gt = CorridorModelFromGt();
  const Eigen::Vector3d direction = Eigen::Vector3d(0.6, -0.3, 0.8).normalized();
  for (const auto& [p, r] : {std::pair{0.25, 5.0}, std::pair{0.1, 2.0}, std::pair{0.6, 12.0}}) {
    RobustAlignmentOptions options;
    options.position_threshold_m = p;
    options.rotation_threshold_deg = r;
    for (const double delta : {-1e-6, 1e-6}) {
      SCOPED_TRACE("p " + std::to_string(p) + ", r " + std::to_string(r) + ", delta " +
                   std::to_string(delta));
      SparseModel displaced = gt;
      Image& centre = displaced.images.at(kCentreImage + 1);
      centre.cam_from_world = PoseFromCenter(centre.cam_from_world.rotation,
                                             Center(centre) + (p + delta) * direction);
      const ModelEvaluation by_position =
          EvaluateModel(Transformed(displaced, model_from_gt), gt, {}, {}, options);
      ASSERT_TRUE(by_position.robust.has_value());
      EXPECT_EQ(by_position.robust->NumWrong(), delta > 0 ? 1u : 0u);
      EXPECT_NEAR(by_position.robust->images[kCentreImage].position_error_m, p + delta, 1e-10);
      EXPECT_EQ(by_position.robust->wrong[kCentreImage], delta > 0);
      ExpectRecovers(by_position.robust->gt_from_model, model_from_gt, 1e-9);

      SparseModel rotated = gt;
      Image& turned = rotated.images.at(5);
      turned.cam_from_world = PoseFromCenter(
          turned.cam_from_world.rotation *
              AxisAngle(r + 1e-6 * (delta > 0 ? 1 : -1), Eigen::Vector3d(0.3, 1, -0.2)),
          Center(turned));
      const ModelEvaluation by_rotation =
          EvaluateModel(Transformed(rotated, model_from_gt), gt, {}, {}, options);
      ASSERT_TRUE(by_rotation.robust.has_value());
      EXPECT_EQ(by_rotation.robust->NumWrong(), delta > 0 ? 1u : 0u);
      EXPECT_NEAR(by_rotation.robust->images[4].rotation_error_deg,
                  r + 1e-6 * (delta > 0 ? 1 : -1), 1e-8);
      EXPECT_LT(by_rotation.robust->images[4].position_error_m, 1e-9);
    }
  }
}

// Thresholds as the options change them: one image 0.4 m off is wrong with
// the default 0.25 m, right with 0.5 m; one turned by 8 degrees is wrong
// with 5, right with 10.
TEST(WrongRegistrations, ThresholdOptionsDecide) {
  const SparseModel gt = CorridorGroundTruth(20);
  SparseModel model = gt;
  Image& shifted = ImageNamed(model, "left/000005.png");
  shifted.cam_from_world =
      PoseFromCenter(shifted.cam_from_world.rotation, Center(shifted) + Eigen::Vector3d(0, 0, 0.4));
  Image& turned = ImageNamed(model, "right/000012.png");
  turned.cam_from_world = PoseFromCenter(
      turned.cam_from_world.rotation * AxisAngle(8, Eigen::Vector3d::UnitZ()), Center(turned));
  RobustAlignmentOptions wide;
  wide.position_threshold_m = 0.5;
  wide.rotation_threshold_deg = 10;
  const ModelEvaluation defaults = EvaluateModel(model, gt, {}, {});
  ASSERT_TRUE(defaults.robust.has_value());
  ASSERT_EQ(defaults.robust->NumWrong(), 2u);
  EXPECT_EQ(defaults.robust->wrong_images[0].name, "left/000005.png");
  EXPECT_NEAR(defaults.robust->wrong_images[0].position_error_m, 0.4, 1e-9);
  EXPECT_EQ(defaults.robust->wrong_images[1].name, "right/000012.png");
  EXPECT_NEAR(defaults.robust->wrong_images[1].rotation_error_deg, 8.0, 1e-9);
  const ModelEvaluation widened = EvaluateModel(model, gt, {}, {}, wide);
  ASSERT_TRUE(widened.robust.has_value());
  EXPECT_EQ(widened.robust->NumWrong(), 0u);
  const nlohmann::ordered_json json = EvaluationToJson(widened);
  EXPECT_EQ(json["wrong_position_threshold_m"], 0.5);
  EXPECT_EQ(json["wrong_rotation_threshold_deg"], 10.0);

  RobustAlignmentOptions bad;
  bad.position_threshold_m = 0;
  std::string error;
  EXPECT_FALSE(bad.Check(&error));
  EXPECT_NE(error.find("--wrong_position_threshold_m"), std::string::npos) << error;
  bad = RobustAlignmentOptions();
  bad.rotation_threshold_deg = -1;
  EXPECT_FALSE(bad.Check(&error));
  EXPECT_NE(error.find("--wrong_rotation_threshold_deg"), std::string::npos) << error;
  EXPECT_THROW(EvaluateModel(model, gt, {}, {}, bad), std::invalid_argument);
}

// With 3 registered images: 3 pairs and 1 triple (the whole model); 0
// wrong for a similarity copy.
TEST(WrongRegistrations, SmallestModelsAreHandled) {
  const SparseModel gt = GridGroundTruth();
  SparseModel three;
  three.cameras = gt.cameras;
  for (const uint32_t id : {1u, 5u, 27u}) three.images[id] = gt.images.at(id);
  const ModelEvaluation e = EvaluateModel(Transformed(three, CorridorModelFromGt()), gt, {}, {});
  ASSERT_TRUE(e.robust.has_value()) << e.robust_failure;
  EXPECT_EQ(e.robust->num_hypotheses, 4u);
  EXPECT_EQ(e.robust->NumWrong(), 0u);
  ExpectRecovers(e.robust->gt_from_model, CorridorModelFromGt(), 1e-9);
}

// What `colmap mapper` did on a generated corridor (/tmp notes): a small
// model whose images, from stations all along the corridor, all look at one
// instance of a repeated sign and were all put in front of it. Here: both
// images of station 6 right, the left images of stations 2, 10, 14 and 18
// (other instances of the sign) within 5 cm of station 6's left camera, with
// its orientation. No similarity brings two of those 4 together onto their
// true places (4 m and more apart) with the images of station 6, so exactly
// those 4 are wrong, and the alignment is the true one.
TEST(WrongRegistrations, ModelCollapsedOntoOneSignInstanceKeepsOneStation) {
  const SparseModel gt = CorridorGroundTruth(20);
  SparseModel collapsed;
  collapsed.cameras = gt.cameras;
  for (const std::string name : {"left/000006.png", "right/000006.png"}) {
    const Image& image = ImageNamed(gt, name);
    collapsed.images[image.image_id] = image;
  }
  const Image& anchor = ImageNamed(gt, "left/000006.png");
  const std::vector<std::pair<std::string, Eigen::Vector3d>> placed = {
      {"left/000002.png", {0.03, 0.01, 0.0}},
      {"left/000010.png", {-0.02, 0.0, 0.04}},
      {"left/000014.png", {0.0, -0.03, -0.02}},
      {"left/000018.png", {0.04, 0.02, 0.01}}};
  for (const auto& [name, offset] : placed) {
    Image image = ImageNamed(gt, name);
    image.cam_from_world =
        PoseFromCenter(anchor.cam_from_world.rotation, Center(anchor) + offset);
    collapsed.images[image.image_id] = image;
  }
  const Sim3d model_from_gt = CorridorModelFromGt();
  const ModelEvaluation e = EvaluateModel(Transformed(collapsed, model_from_gt), gt, {}, {});
  ASSERT_TRUE(e.robust.has_value()) << e.robust_failure;
  ASSERT_EQ(e.robust->NumWrong(), 4u);
  for (size_t i = 0; i < placed.size(); ++i) {
    EXPECT_EQ(e.robust->wrong_images[i].name, placed[i].first);
  }
  EXPECT_EQ(e.robust->num_inliers, 2u);
  ExpectRecovers(e.robust->gt_from_model, model_from_gt, 1e-9);
  EXPECT_GT(e.robust->gt_from_model.scale, 0.0);
}

// A folder of models as `colmap mapper` writes them: each evaluated, with
// the totals; a non-numbered subfolder is ignored.
TEST(WrongRegistrations, ProgramEvaluatesEveryNumberedModelOfAFolder) {
  TempDir dir("evaluation_models");
  const SparseModel gt = CorridorGroundTruth(20);
  const std::string gt_path = dir.File("ground_truth");
  WriteSparseModel(gt, gt_path, ModelFormat::kText);
  WriteRigConfig(TrueRig(), gt_path + "/rig.json");
  // Model 0: stations 0-11 with 2 images misplaced by 4 m.
  SparseModel model0, model1, model2;
  model0.cameras = model1.cameras = model2.cameras = gt.cameras;
  for (const auto& [id, image] : gt.images) {
    const int station = std::stoi(image.name.substr(image.name.find('/') + 1, 6));
    if (station <= 11) model0.images[id] = image;
    if (station >= 11 && station <= 17) model1.images[id] = image;  // 11 in both
    if (station == 19) model2.images[id] = image;
  }
  for (const std::string name : {"left/000002.png", "right/000009.png"}) {
    ImageNamed(model0, name).cam_from_world =
        PoseFromCenter(ImageNamed(model0, name).cam_from_world.rotation,
                       Center(ImageNamed(model0, name)) + Eigen::Vector3d(4, 0, 0));
  }
  // Model 1: one image turned around.
  Image& turned = ImageNamed(model1, "left/000016.png");
  turned.cam_from_world = PoseFromCenter(
      turned.cam_from_world.rotation * AxisAngle(180, Eigen::Vector3d::UnitY()), Center(turned));
  const std::string sparse = dir.File("sparse");
  WriteSparseModel(Transformed(model0, CorridorModelFromGt()), sparse + "/0", ModelFormat::kBinary);
  WriteSparseModel(model1, sparse + "/1", ModelFormat::kText);
  WriteSparseModel(model2, sparse + "/2", ModelFormat::kBinary);  // 2 images: unevaluated
  fs::create_directories(sparse + "/notes");
  test::WriteStringToFile(sparse + "/notes/readme.txt", "not a model");
  fs::create_directories(sparse + "/10");  // numbered but no model
  EXPECT_EQ(NumberedModelFolders(sparse),
            (std::vector<std::string>{sparse + "/0", sparse + "/1", sparse + "/2"}));
  EXPECT_TRUE(NumberedModelFolders(sparse + "/0").empty());

  EvaluationOptions options;
  options.model_path = sparse;
  options.ground_truth_path = gt_path;
  options.output_path = dir.File("eval.json");
  std::ostringstream out, err;
  ASSERT_EQ(RunEvaluation(options, out, err), 0) << err.str();
  const std::string table = out.str();
  EXPECT_NE(table.find("=== model 0 (" + sparse + "/0)"), std::string::npos) << table;
  EXPECT_NE(table.find("=== model 2 (" + sparse + "/2)"), std::string::npos) << table;
  EXPECT_NE(table.find("=== all 3 model(s)"), std::string::npos) << table;
  EXPECT_NE(table.find("wrong registrations       3\n"), std::string::npos) << table;
  EXPECT_NE(table.find("registered (sum)          40\n"), std::string::npos) << table;

  const nlohmann::json json = nlohmann::json::parse(test::ReadFileToString(options.output_path));
  EXPECT_EQ(json["multi_model"], true);
  EXPECT_EQ(json["model_path"], sparse);
  EXPECT_EQ(json["num_models"], 3);
  EXPECT_EQ(json["num_ground_truth_images"], 40);
  EXPECT_EQ(json["num_registered"], 24 + 14 + 2);
  EXPECT_EQ(json["num_distinct_registered"], 24 + 12 + 2);
  EXPECT_EQ(json["num_wrong_registrations"], 3);
  EXPECT_EQ(json["num_registered_unevaluated"], 2);
  EXPECT_EQ(json["missing_images"],
            nlohmann::json::array({"left/000018.png", "right/000018.png"}));
  ASSERT_EQ(json["models"].size(), 3u);
  const nlohmann::json& m0 = json["models"][0];
  EXPECT_EQ(m0["name"], "0");
  EXPECT_EQ(m0["model_path"], sparse + "/0");
  EXPECT_EQ(m0["num_registered"], 24);
  EXPECT_EQ(m0["num_wrong_registrations"], 2);
  EXPECT_EQ(m0["wrong_registrations"],
            nlohmann::json::array({"left/000002.png", "right/000009.png"}));
  EXPECT_NEAR(m0["robust"]["scale"].get<double>(), 1 / 0.37, 1e-9);
  EXPECT_EQ(json["models"][1]["num_wrong_registrations"], 1);
  EXPECT_EQ(json["models"][1]["wrong_registrations"], nlohmann::json::array({"left/000016.png"}));
  EXPECT_NEAR(json["models"][1]["robust"]["wrong_images"][0]["rotation_error_deg"].get<double>(),
              180.0, 1e-6);
  EXPECT_TRUE(json["models"][2]["num_wrong_registrations"].is_null());
  EXPECT_EQ(json["models"][2]["alignment_determined"], false);
  EXPECT_TRUE(json["models"][2]["estimated_rig_path"].is_null());
  EXPECT_EQ(json["true_rig_path"], gt_path + "/rig.json");
  EXPECT_TRUE(json["models"][0]["rig"].is_null());

  // One model of the folder named directly: the single-model report.
  options.model_path = sparse + "/1";
  options.robust.rotation_threshold_deg = 179;  // the turned image is off by 180
  out.str("");
  ASSERT_EQ(RunEvaluation(options, out, err), 0) << err.str();
  const nlohmann::json single = nlohmann::json::parse(test::ReadFileToString(options.output_path));
  EXPECT_FALSE(single.contains("multi_model"));
  EXPECT_EQ(single["num_wrong_registrations"], 1);
  EXPECT_EQ(single["wrong_rotation_threshold_deg"], 179.0);

  // Bad thresholds are usage errors.
  options.robust.position_threshold_m = -1;
  err.str("");
  EXPECT_EQ(RunEvaluation(options, out, err), 2);
  EXPECT_NE(err.str().find("--wrong_position_threshold_m"), std::string::npos) << err.str();
}

RigConfig TrueRig() {
  RigConfig rig;
  RigCameraConfig left, right;
  left.image_prefix = "left/";
  left.ref_sensor = true;
  right.image_prefix = "right/";
  right.cam_from_rig = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.3, 0, 0));
  rig.cameras = {left, right};
  rig.lidar_from_rig = Rigid3d(Eigen::Quaterniond(0.5, -0.5, 0.5, -0.5),
                               Eigen::Vector3d(0.1, -0.2, 0.05));
  return rig;
}

TEST(Evaluation, RigErrorsOfPerturbedCalibration) {
  const SparseModel gt = GridGroundTruth();
  const RigConfig truth = TrueRig();
  RigConfig estimated = truth;
  // lidar_from_rig off by 5 cm and 2 degrees.
  estimated.lidar_from_rig->translation += 0.05 * Eigen::Vector3d(1, 2, -2).normalized();
  estimated.lidar_from_rig->rotation =
      estimated.lidar_from_rig->rotation * AxisAngle(2.0, Eigen::Vector3d(1, 0, 1));
  // The right camera off by (-2, 1, 0) mm and 0.5 degrees.
  estimated.cameras[1].cam_from_rig.translation += Eigen::Vector3d(-0.002, 0.001, 0);
  estimated.cameras[1].cam_from_rig.rotation = AxisAngle(0.5, Eigen::Vector3d::UnitY());

  const ModelEvaluation e = EvaluateModel(gt, gt, estimated, truth);
  ASSERT_TRUE(e.rig.has_value()) << e.rig_failure;
  ASSERT_TRUE(e.rig->lidar_from_rig.has_value());
  EXPECT_NEAR(e.rig->lidar_from_rig->translation_error_m, 0.05, /*max_error_m=*/1e-12);
  EXPECT_NEAR(e.rig->lidar_from_rig->rotation_error_deg, 2.0, /*max_error_deg=*/1e-9);
  ASSERT_EQ(e.rig->cameras.size(), 1u);
  const RigCameraError& right = e.rig->cameras[0];
  EXPECT_EQ(right.image_prefix, "right/");
  EXPECT_NEAR(right.cam_from_rig.translation_error_m, std::sqrt(5e-6), /*max_error_m=*/1e-12);
  EXPECT_NEAR(right.cam_from_rig.rotation_error_deg, 0.5, /*max_error_deg=*/1e-9);
  EXPECT_NEAR(right.baseline_error_m, std::hypot(0.302, 0.001) - 0.3, /*max_error_m=*/1e-12);

  const nlohmann::ordered_json json = EvaluationToJson(e);
  EXPECT_NEAR(json["rig"]["lidar_from_rig"]["translation_error_m"].get<double>(), 0.05, 1e-12);
  EXPECT_EQ(json["rig"]["cam_from_rig"][0]["image_prefix"], "right/");
  const std::string table = EvaluationTable(e);
  EXPECT_NE(table.find("lidar_from_rig               0.050000          2.0000"), std::string::npos)
      << table;
}

TEST(Evaluation, RigComparesOnlyWhatBothRigsHold) {
  const SparseModel gt = GridGroundTruth();
  RigConfig no_lidar = TrueRig();
  no_lidar.lidar_from_rig.reset();
  const ModelEvaluation e = EvaluateModel(gt, gt, no_lidar, TrueRig());
  ASSERT_TRUE(e.rig.has_value());
  EXPECT_FALSE(e.rig->lidar_from_rig.has_value());
  EXPECT_EQ(e.rig->cameras.size(), 1u);
  EXPECT_TRUE(EvaluationToJson(e)["rig"]["lidar_from_rig"].is_null());
  EXPECT_NE(EvaluationTable(e).find("not in both rigs"), std::string::npos);

  const ModelEvaluation no_truth = EvaluateModel(gt, gt, TrueRig(), std::nullopt);
  EXPECT_FALSE(no_truth.rig.has_value());
  EXPECT_EQ(no_truth.rig_failure, "no ground-truth rig config");
  EXPECT_TRUE(EvaluationToJson(no_truth)["rig"].is_null());

  RigConfig right_reference = TrueRig();
  right_reference.cameras[0].ref_sensor = false;
  right_reference.cameras[1].ref_sensor = true;
  const ModelEvaluation other_reference = EvaluateModel(gt, gt, right_reference, TrueRig());
  EXPECT_FALSE(other_reference.rig.has_value());
  EXPECT_NE(other_reference.rig_failure.find("reference cameras differ"), std::string::npos);
}

// A dataset on disk: ground_truth/ (text model + rig.json) and a binary
// model with its refined rig in MODEL/rig.json.
struct DatasetFiles {
  TempDir dir{"evaluation"};
  std::string ground_truth = dir.File("ground_truth");
  std::string model = dir.File("model");
};

TEST(Evaluation, ProgramPrintsTableAndWritesJsonWithModelRig) {
  DatasetFiles files;
  const SparseModel gt = GridGroundTruth();
  WriteSparseModel(gt, files.ground_truth, ModelFormat::kText);
  WriteRigConfig(TrueRig(), files.ground_truth + "/rig.json");
  SparseModel model = gt;
  model.images.erase(1);
  WriteSparseModel(model, files.model, ModelFormat::kBinary);
  RigConfig refined = TrueRig();
  refined.lidar_from_rig->translation.x() += 0.05;
  WriteRigConfig(refined, files.model + "/rig.json");

  EvaluationOptions options;
  options.model_path = files.model;
  options.ground_truth_path = files.ground_truth;
  options.output_path = files.dir.File("out/eval.json");
  std::ostringstream out, err;
  ASSERT_EQ(RunEvaluation(options, out, err), 0) << err.str();
  EXPECT_EQ(err.str(), "");
  EXPECT_NE(out.str().find("registered                26 (96.3 %)"), std::string::npos)
      << out.str();
  EXPECT_NE(out.str().find("similarity"), std::string::npos);
  EXPECT_NE(out.str().find("lidar_from_rig               0.050000"), std::string::npos)
      << out.str();

  ASSERT_TRUE(fs::exists(options.output_path));
  EXPECT_FALSE(fs::exists(options.output_path + ".tmp"));
  const nlohmann::json json = nlohmann::json::parse(test::ReadFileToString(options.output_path));
  EXPECT_EQ(json["model_path"], files.model);
  EXPECT_EQ(json["estimated_rig_path"], files.model + "/rig.json");
  EXPECT_EQ(json["true_rig_path"], files.ground_truth + "/rig.json");
  EXPECT_EQ(json["num_ground_truth_images"], 27);
  EXPECT_EQ(json["num_registered"], 26);
  EXPECT_EQ(json["missing_images"], nlohmann::json::array({"img_00.png"}));
  EXPECT_EQ(json["alignment_determined"], true);
  EXPECT_LT(json["similarity"]["ate_max_m"].get<double>(), /*max_ate_m=*/1e-12);
  EXPECT_NEAR(json["rig"]["lidar_from_rig"]["translation_error_m"].get<double>(), 0.05, 1e-12);
  EXPECT_EQ(json["images"].size(), 26u);

  // An explicit --rig_config wins over MODEL/rig.json.
  options.rig_config_path = files.ground_truth + "/rig.json";
  out.str("");
  ASSERT_EQ(RunEvaluation(options, out, err), 0) << err.str();
  const nlohmann::json again = nlohmann::json::parse(test::ReadFileToString(options.output_path));
  EXPECT_EQ(again["estimated_rig_path"], options.rig_config_path);
  EXPECT_EQ(again["rig"]["lidar_from_rig"]["translation_error_m"].get<double>(), 0.0);
}

TEST(Evaluation, ProgramNamesTheUnreadableInput) {
  DatasetFiles files;
  const SparseModel gt = GridGroundTruth();
  WriteSparseModel(gt, files.ground_truth, ModelFormat::kText);
  WriteSparseModel(gt, files.model, ModelFormat::kBinary);

  auto run = [](const EvaluationOptions& options, std::string* err_text) {
    std::ostringstream out, err;
    const int code = RunEvaluation(options, out, err);
    *err_text = err.str();
    return code;
  };
  std::string err;
  EvaluationOptions options;
  options.model_path = files.dir.File("no_such_model");
  options.ground_truth_path = files.ground_truth;
  EXPECT_EQ(run(options, &err), 1);
  EXPECT_EQ(err.rfind("error: ", 0), 0u) << err;
  EXPECT_NE(err.find(options.model_path), std::string::npos) << err;

  options.model_path = files.model;
  options.ground_truth_path = files.dir.File("no_such_ground_truth");
  EXPECT_EQ(run(options, &err), 1);
  EXPECT_NE(err.find(options.ground_truth_path), std::string::npos) << err;

  options.ground_truth_path = files.ground_truth;
  options.rig_config_path = files.dir.File("no_such_rig.json");
  EXPECT_EQ(run(options, &err), 1);
  EXPECT_NE(err.find(options.rig_config_path), std::string::npos) << err;

  test::WriteStringToFile(files.ground_truth + "/rig.json", "[{\"cameras\": 3}]");
  options.rig_config_path.clear();
  EXPECT_EQ(run(options, &err), 1);
  EXPECT_NE(err.find(files.ground_truth + "/rig.json"), std::string::npos) << err;

  options.output_path = files.model + "/images.bin/eval.json";  // under a file
  fs::remove(files.ground_truth + "/rig.json");
  EXPECT_EQ(run(options, &err), 1);
  EXPECT_NE(err.find("images.bin"), std::string::npos) << err;

  EXPECT_EQ(run(EvaluationOptions{}, &err), 2);
  EXPECT_NE(err.find("--model_path"), std::string::npos) << err;
  options.ground_truth_path.clear();
  EXPECT_EQ(run(options, &err), 2);
  EXPECT_NE(err.find("--ground_truth_path"), std::string::npos) << err;
}

// Runs `colmap ARGS` headless; fails the test (with COLMAP's output) if it
// does not exit 0.
void Colmap(const std::string& args) {
  const std::string command =
      std::string(test::kColmapEnv) + test::ColmapExecutable() + " " + args;
  const test::CommandResult result = test::RunCommand(command);
  ASSERT_EQ(result.exit_code, 0) << command << "\n" << result.out << result.err;
}

// The demo images through COLMAP's own pipeline (feature_extractor,
// exhaustive_matcher, mapper), evaluated against their true poses.
TEST(Evaluation, ReadsAndScoresColmapMapperModel) {
  if (test::ColmapExecutable().empty()) {
    GTEST_SKIP() << "the colmap program is not installed; skipping";
  }
  TempDir dir("evaluation_mapper");
  DemoImagesOptions demo_options;
  demo_options.num_stations = 4;
  demo_options.width = 640;
  demo_options.height = 480;
  const DemoImages demo = WriteDemoImages(demo_options, dir.File("images"));

  const SparseModel gt = DemoGroundTruthModel(demo);
  const std::string gt_path = dir.File("ground_truth");
  WriteSparseModel(gt, gt_path, ModelFormat::kText);

  const std::string database = dir.File("database.db");
  const auto& p = demo.camera.params;
  const std::string params = std::to_string(p[0]) + "," + std::to_string(p[1]) + "," +
                             std::to_string(p[2]) + "," + std::to_string(p[3]);
  ASSERT_NO_FATAL_FAILURE(Colmap(
      "feature_extractor --database_path " + database + " --image_path " + dir.File("images") +
      " --ImageReader.single_camera_per_folder 1 --ImageReader.camera_model PINHOLE"
      " --ImageReader.camera_params " + params +
      " --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads 2"));
  ASSERT_NO_FATAL_FAILURE(Colmap("exhaustive_matcher --database_path " + database +
                                 " --SiftMatching.use_gpu 0 --SiftMatching.num_threads 2"));
  fs::create_directories(dir.File("sparse"));
  ASSERT_NO_FATAL_FAILURE(Colmap(
      "mapper --database_path " + database + " --image_path " + dir.File("images") +
      " --output_path " + dir.File("sparse") +
      " --Mapper.ba_refine_focal_length 0 --Mapper.ba_refine_principal_point 0"
      " --Mapper.ba_refine_extra_params 0 --Mapper.num_threads 2"));

  EvaluationOptions options;
  options.model_path = dir.File("sparse/0");
  options.ground_truth_path = gt_path;
  options.output_path = dir.File("eval.json");
  std::ostringstream out, err;
  ASSERT_EQ(RunEvaluation(options, out, err), 0) << err.str();
  const std::string table = out.str();
  const nlohmann::json json = nlohmann::json::parse(test::ReadFileToString(options.output_path));
  EXPECT_EQ(json["num_registered"], 8) << table;
  EXPECT_EQ(json["num_images_not_in_ground_truth"], 0) << table;
  ASSERT_EQ(json["alignment_determined"], true) << table;
  const nlohmann::json& sim = json["similarity"];
  // Measured: RMSE 0.6 mm, max 0.8 mm, rotation median 0.07 deg, max 0.08.
  EXPECT_LT(sim["ate_rmse_m"].get<double>(), /*max_ate_rmse_m=*/0.005) << table;
  EXPECT_LT(sim["ate_max_m"].get<double>(), /*max_ate_m=*/0.005) << table;
  EXPECT_LT(sim["rotation_median_deg"].get<double>(), /*max_rotation_median_deg=*/0.5) << table;
  EXPECT_LT(sim["rotation_max_deg"].get<double>(), /*max_rotation_deg=*/0.5) << table;
  // COLMAP's scale is arbitrary: only checked to be positive.
  EXPECT_GT(sim["scale"].get<double>(), 0.0) << table;
  // No wrong registration on this easy scene.
  EXPECT_EQ(json["num_wrong_registrations"], 0) << table;
  EXPECT_TRUE(json["rig"].is_null());
  RecordProperty("similarity_ate_rmse_m", std::to_string(sim["ate_rmse_m"].get<double>()));
  RecordProperty("similarity_rotation_median_deg",
                 std::to_string(sim["rotation_median_deg"].get<double>()));
}

}  // namespace
}  // namespace colmap_lidar
