// Relative motion between stereo stations (paper, "Relative Motion
// Estimation"): exact and noisy synthetic correspondences of every view type,
// the choice of the type, degenerate input and options.
#include "stereo_rig/relative_motion.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace colmap_lidar {
namespace {

constexpr double kDegToRad = M_PI / 180.0;

// PINHOLE f = 800, 1024 x 768, baseline 0.4 m, right camera rotated 0.3 deg.
StereoRig MakeRig() {
  StereoRig rig;
  rig.left = Camera::FromFocalLength(CameraModelId::kPinhole, 800, 1024, 768);
  rig.right = rig.left;
  const Eigen::Quaterniond rotation(Eigen::AngleAxisd(
      0.3 * kDegToRad, Eigen::Vector3d(0.2, 1.0, 0.1).normalized()));
  // The right camera's centre is 0.4 m along the left camera's x axis.
  rig.right_from_left =
      Rigid3d(rotation, -(rotation * Eigen::Vector3d(0.4, 0, 0)));
  return rig;
}

Eigen::Vector3d RandomUnitVector(std::mt19937* rng) {
  std::normal_distribution<double> normal(0, 1);
  Eigen::Vector3d v(normal(*rng), normal(*rng), normal(*rng));
  return v.normalized();
}

// Station j 0.5-1.5 m from station i, rotated by up to 15 deg.
Rigid3d RandomStationMotion(std::mt19937* rng) {
  std::uniform_real_distribution<double> angle_deg(0, 15);
  std::uniform_real_distribution<double> distance_m(0.5, 1.5);
  const Eigen::Quaterniond rotation(
      Eigen::AngleAxisd(angle_deg(*rng) * kDegToRad, RandomUnitVector(rng)));
  const Eigen::Vector3d center_j_in_i = distance_m(*rng) * RandomUnitVector(rng);
  return Rigid3d(rotation, -(rotation * center_j_in_i));
}


struct Scene {
  StereoRig rig = MakeRig();
  Rigid3d left_j_from_left_i;

  Rigid3d CamFromLeftI(int view) const {
    const Rigid3d station =
        view < 2 ? Rigid3d() : left_j_from_left_i;
    return view % 2 == 0 ? station : rig.right_from_left * station;
  }
  const Camera& CameraOf(int view) const {
    return view % 2 == 0 ? rig.left : rig.right;
  }
  // The pixel of a point (frame left_i) in a view, if inside the image.
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& point,
                                         int view) const {
    const Eigen::Vector3d in_cam = CamFromLeftI(view) * point;
    if (in_cam.z() < 0.5) return std::nullopt;
    const Eigen::Vector2d pixel = CameraOf(view).ImgFromCam(in_cam.hnormalized());
    const Camera& camera = CameraOf(view);
    if (pixel.x() < 0 || pixel.y() < 0 || pixel.x() > camera.width ||
        pixel.y() > camera.height) {
      return std::nullopt;
    }
    return pixel;
  }
};

// A point 3-8 m in front of view i that is visible in all views of `type`,
// with its (optionally noisy) pixels in exactly those views; with
// probability `outlier_ratio` one of the pixels is replaced by a random
// pixel of the image.
StationCorrespondence RandomCorrespondence(const Scene& scene, ViewType type,
                                           double noise_px,
                                           double outlier_ratio,
                                           std::mt19937* rng) {
  const Camera& camera = scene.rig.left;
  std::uniform_real_distribution<double> u(0, camera.width);
  std::uniform_real_distribution<double> v(0, camera.height);
  std::uniform_real_distribution<double> depth_m(3, 8);
  std::uniform_real_distribution<double> unit(0, 1);
  std::normal_distribution<double> noise(0, noise_px);
  const std::array<bool, 4> views = ViewsOf(type);
  for (;;) {
    const Eigen::Vector3d point =
        depth_m(*rng) * camera.CamFromImg(Eigen::Vector2d(u(*rng), v(*rng)))
                            .homogeneous();
    StationCorrespondence correspondence;
    bool visible = true;
    for (int view = 0; view < 4 && visible; ++view) {
      if (!views[view]) continue;
      correspondence.pixels[view] = scene.Project(point, view);
      visible = correspondence.pixels[view].has_value();
      if (visible && noise_px > 0) {
        *correspondence.pixels[view] += Eigen::Vector2d(noise(*rng), noise(*rng));
      }
    }
    if (!visible) continue;
    if (unit(*rng) < outlier_ratio) {
      std::vector<int> observed;
      for (int view = 0; view < 4; ++view) {
        if (views[view]) observed.push_back(view);
      }
      const int view = observed[std::uniform_int_distribution<int>(
          0, static_cast<int>(observed.size()) - 1)(*rng)];
      correspondence.pixels[view] = Eigen::Vector2d(u(*rng), v(*rng));
    }
    return correspondence;
  }
}

std::vector<StationCorrespondence> RandomCorrespondences(
    const Scene& scene, ViewType type, int count, double noise_px,
    double outlier_ratio, std::mt19937* rng) {
  std::vector<StationCorrespondence> correspondences;
  for (int n = 0; n < count; ++n) {
    correspondences.push_back(
        RandomCorrespondence(scene, type, noise_px, outlier_ratio, rng));
  }
  return correspondences;
}

double RotationErrorDeg(const Rigid3d& estimate, const Rigid3d& truth) {
  return RotationDistanceDeg(estimate.rotation, truth.rotation);
}

double TranslationErrorM(const Rigid3d& estimate, const Rigid3d& truth) {
  return (estimate.translation - truth.translation).norm();
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : (values[n / 2 - 1] + values[n / 2]) / 2;
}

const char* kTypeNames[] = {"3view_ijk", "3view_ijl", "3view_ikl", "3view_jkl",
                            "4view"};

// Exact pixels of `type`, plus correspondences of the other types that must
// be ignored.
void ExpectExactMotion(ViewType type, uint32_t seed) {
  std::mt19937 rng(seed);
  Scene scene;
  scene.left_j_from_left_i = RandomStationMotion(&rng);
  std::vector<StationCorrespondence> correspondences =
      RandomCorrespondences(scene, type, 60, /*noise_px=*/0,
                            /*outlier_ratio=*/0, &rng);
  for (ViewType other : AllViewTypes()) {
    if (other == type) continue;
    for (const StationCorrespondence& c : RandomCorrespondences(
             scene, other, 10, /*noise_px=*/0, /*outlier_ratio=*/1, &rng)) {
      correspondences.push_back(c);
    }
  }
  const RelativeMotion motion = EstimateRelativeMotion(
      scene.rig, type, correspondences, RelativeMotionOptions());
  ASSERT_TRUE(motion.success) << motion.failure_reason;
  EXPECT_EQ(motion.view_type, type);
  EXPECT_EQ(motion.num_correspondences, 60);
  EXPECT_EQ(motion.num_inliers, 60);
  EXPECT_LT(RotationErrorDeg(motion.left_j_from_left_i,
                             scene.left_j_from_left_i),
            /*max_rotation_error_deg=*/1e-6);
  EXPECT_LT(TranslationErrorM(motion.left_j_from_left_i,
                              scene.left_j_from_left_i),
            /*max_translation_error_m=*/1e-6);
  EXPECT_LT(motion.median_reprojection_error_px,
            /*max_median_reprojection_error_px=*/1e-6);
}

TEST(RelativeMotion, ThreeViewIJKExactCorrespondences) {
  ExpectExactMotion(ViewType::kIJK, 101);
}
TEST(RelativeMotion, ThreeViewIJLExactCorrespondences) {
  ExpectExactMotion(ViewType::kIJL, 102);
}
TEST(RelativeMotion, ThreeViewIKLExactCorrespondences) {
  ExpectExactMotion(ViewType::kIKL, 103);
}
TEST(RelativeMotion, ThreeViewJKLExactCorrespondences) {
  ExpectExactMotion(ViewType::kJKL, 104);
}
TEST(RelativeMotion, FourViewExactCorrespondences) {
  ExpectExactMotion(ViewType::kFourView, 105);
}

// 100 trials (own pose, points and RANSAC seed each) with 1 px Gaussian noise
// and 30% outliers, ~100 correspondences per trial.
void ExpectAccurateUnderNoise(ViewType type, uint32_t seed) {
  constexpr int kNumTrials = 100;
  std::mt19937 rng(seed);
  std::vector<double> rotation_errors_deg;
  std::vector<double> translation_errors_m;
  std::vector<double> inlier_ratios;
  int num_failures = 0;
  for (int trial = 0; trial < kNumTrials; ++trial) {
    Scene scene;
    scene.left_j_from_left_i = RandomStationMotion(&rng);
    const std::vector<StationCorrespondence> correspondences =
        RandomCorrespondences(scene, type, 100, /*noise_px=*/1.0,
                              /*outlier_ratio=*/0.3, &rng);
    RelativeMotionOptions options;
    options.random_seed = trial;
    const RelativeMotion motion =
        EstimateRelativeMotion(scene.rig, type, correspondences, options);
    if (!motion.success) {
      ++num_failures;
      ADD_FAILURE() << "trial " << trial << ": " << motion.failure_reason;
      continue;
    }
    rotation_errors_deg.push_back(
        RotationErrorDeg(motion.left_j_from_left_i, scene.left_j_from_left_i));
    translation_errors_m.push_back(
        TranslationErrorM(motion.left_j_from_left_i, scene.left_j_from_left_i));
    inlier_ratios.push_back(motion.num_inliers / 100.0);
  }
  ASSERT_FALSE(rotation_errors_deg.empty());
  const double median_rotation_deg = Median(rotation_errors_deg);
  const double median_translation_m = Median(translation_errors_m);
  const std::string name = kTypeNames[static_cast<int>(type)];
  std::cout << name << ": median rotation error " << median_rotation_deg
            << " deg, median translation error " << median_translation_m
            << " m, max rotation error "
            << *std::max_element(rotation_errors_deg.begin(),
                                 rotation_errors_deg.end())
            << " deg, max translation error "
            << *std::max_element(translation_errors_m.begin(),
                                 translation_errors_m.end())
            << " m, median inlier ratio " << Median(inlier_ratios)
            << ", failures " << num_failures << "/" << kNumTrials << "\n";
  ::testing::Test::RecordProperty("median_rotation_error_deg",
                                  std::to_string(median_rotation_deg));
  ::testing::Test::RecordProperty("median_translation_error_m",
                                  std::to_string(median_translation_m));
  EXPECT_LT(median_rotation_deg, /*max_median_rotation_error_deg=*/0.1);
  EXPECT_LT(median_translation_m, /*max_median_translation_error_m=*/0.01);
}

TEST(RelativeMotion, ThreeViewIJKNoiseAndOutliers) {
  ExpectAccurateUnderNoise(ViewType::kIJK, 201);
}
TEST(RelativeMotion, ThreeViewIJLNoiseAndOutliers) {
  ExpectAccurateUnderNoise(ViewType::kIJL, 202);
}
TEST(RelativeMotion, ThreeViewIKLNoiseAndOutliers) {
  ExpectAccurateUnderNoise(ViewType::kIKL, 203);
}
TEST(RelativeMotion, ThreeViewJKLNoiseAndOutliers) {
  ExpectAccurateUnderNoise(ViewType::kJKL, 204);
}
TEST(RelativeMotion, FourViewNoiseAndOutliers) {
  ExpectAccurateUnderNoise(ViewType::kFourView, 205);
}

// The motion's covariance against its own scatter: over 200 trials with
// 0.5 px Gaussian noise and no outlier, the squared Mahalanobis distance of
// the true motion from the estimate under the reported covariance has the
// mean of chi-square with 6 degrees of freedom, and exceeds its 99.9%
// quantile (22.46) about as rarely.
void ExpectCovarianceMatchesScatter(ViewType type, uint32_t seed) {
  constexpr int kNumTrials = 200;
  std::mt19937 rng(seed);
  std::vector<double> distances_sq;
  for (int trial = 0; trial < kNumTrials; ++trial) {
    Scene scene;
    scene.left_j_from_left_i = RandomStationMotion(&rng);
    const std::vector<StationCorrespondence> correspondences =
        RandomCorrespondences(scene, type, 80, /*noise_px=*/0.5, /*outlier_ratio=*/0, &rng);
    RelativeMotionOptions options;
    options.random_seed = trial;
    const RelativeMotion motion =
        EstimateRelativeMotion(scene.rig, type, correspondences, options);
    ASSERT_TRUE(motion.success) << motion.failure_reason;
    ASSERT_TRUE(motion.covariance.has_value());
    // true = Exp(delta) * estimate.
    const Vector6d delta = Log(scene.left_j_from_left_i * motion.left_j_from_left_i.Inverse());
    distances_sq.push_back(delta.dot(motion.covariance->ldlt().solve(delta)));
  }
  double mean = 0;
  int beyond = 0;
  for (const double d : distances_sq) {
    mean += d / kNumTrials;
    beyond += d > 22.46 ? 1 : 0;
  }
  std::cout << kTypeNames[static_cast<int>(type)] << ": mean squared Mahalanobis distance "
            << mean << " (chi-square 6: 6), beyond 22.46: " << beyond << " of " << kNumTrials
            << "\n";
  EXPECT_GT(mean, /*min_mean=*/4.5);
  EXPECT_LT(mean, /*max_mean=*/8.0);
  EXPECT_LE(beyond, /*max_beyond=*/4);  // 0.2 expected
}

TEST(RelativeMotion, ThreeViewCovarianceMatchesTheScatter) {
  ExpectCovarianceMatchesScatter(ViewType::kIJK, 71);
}

TEST(RelativeMotion, FourViewCovarianceMatchesTheScatter) {
  ExpectCovarianceMatchesScatter(ViewType::kFourView, 72);
}

TEST(RelativeMotion, SameSeedGivesSameResult) {
  std::mt19937 rng(301);
  Scene scene;
  scene.left_j_from_left_i = RandomStationMotion(&rng);
  for (ViewType type : {ViewType::kIJK, ViewType::kFourView}) {
    const std::vector<StationCorrespondence> correspondences =
        RandomCorrespondences(scene, type, 100, 1.0, 0.3, &rng);
    RelativeMotionOptions options;
    options.random_seed = 7;
    const RelativeMotion a =
        EstimateRelativeMotion(scene.rig, type, correspondences, options);
    const RelativeMotion b =
        EstimateRelativeMotion(scene.rig, type, correspondences, options);
    ASSERT_TRUE(a.success) << a.failure_reason;
    EXPECT_EQ(a.num_inliers, b.num_inliers);
    EXPECT_EQ(a.left_j_from_left_i.ToParams(), b.left_j_from_left_i.ToParams());
  }
}

TEST(RelativeMotion, BestTypePicksTheTypeWithMostCorrespondences) {
  std::mt19937 rng(401);
  Scene scene;
  scene.left_j_from_left_i = RandomStationMotion(&rng);
  std::vector<StationCorrespondence> correspondences;
  const std::vector<std::pair<ViewType, int>> counts = {
      {ViewType::kIJK, 30}, {ViewType::kJKL, 50}, {ViewType::kFourView, 40},
      {ViewType::kIKL, 5}};
  for (const auto& [type, count] : counts) {
    for (const StationCorrespondence& c :
         RandomCorrespondences(scene, type, count, 0.5, 0.1, &rng)) {
      correspondences.push_back(c);
    }
  }
  // Correspondences in fewer than 3 views are ignored.
  StationCorrespondence two_views;
  two_views.pixels[0] = Eigen::Vector2d(100, 100);
  two_views.pixels[2] = Eigen::Vector2d(120, 100);
  correspondences.insert(correspondences.end(), 60, two_views);

  const RelativeMotion motion = EstimateRelativeMotionBestType(
      scene.rig, correspondences, RelativeMotionOptions());
  ASSERT_TRUE(motion.success) << motion.failure_reason;
  EXPECT_EQ(motion.view_type, ViewType::kJKL);
  EXPECT_EQ(motion.num_correspondences, 50);
  EXPECT_LT(RotationErrorDeg(motion.left_j_from_left_i,
                             scene.left_j_from_left_i),
            /*max_rotation_error_deg=*/0.5);
  EXPECT_LT(TranslationErrorM(motion.left_j_from_left_i,
                              scene.left_j_from_left_i),
            /*max_translation_error_m=*/0.05);
}

TEST(RelativeMotion, BestTypeWithoutCorrespondencesFails) {
  const RelativeMotion motion =
      EstimateRelativeMotionBestType(MakeRig(), {}, RelativeMotionOptions());
  EXPECT_FALSE(motion.success);
  EXPECT_EQ(motion.failure_reason, "too few correspondences: 0 < 12");
}

TEST(RelativeMotion, FewerThanThreeCorrespondencesFail) {
  std::mt19937 rng(501);
  Scene scene;
  scene.left_j_from_left_i = RandomStationMotion(&rng);
  RelativeMotionOptions options;
  options.min_num_inliers = 3;
  for (ViewType type : AllViewTypes()) {
    const RelativeMotion motion = EstimateRelativeMotion(
        scene.rig, type, RandomCorrespondences(scene, type, 2, 0, 0, &rng),
        options);
    EXPECT_FALSE(motion.success);
    EXPECT_EQ(motion.num_correspondences, 2);
    const std::string minimum = type == ViewType::kFourView ? "3" : "4";
    EXPECT_EQ(motion.failure_reason, "too few correspondences: 2 < " + minimum)
        << ViewTypeName(type);
  }
}

TEST(RelativeMotion, CollinearPointsFail) {
  std::mt19937 rng(601);
  Scene scene;
  scene.left_j_from_left_i = RandomStationMotion(&rng);
  std::uniform_real_distribution<double> along(-1, 1);
  for (ViewType type : AllViewTypes()) {
    const std::array<bool, 4> views = ViewsOf(type);
    std::vector<StationCorrespondence> correspondences;
    while (correspondences.size() < 40) {
      const Eigen::Vector3d point =
          Eigen::Vector3d(0.2, 0.1, 5.0) +
          along(rng) * Eigen::Vector3d(1.0, 0.3, 0.5);
      StationCorrespondence c;
      bool visible = true;
      for (int view = 0; view < 4; ++view) {
        if (!views[view]) continue;
        c.pixels[view] = scene.Project(point, view);
        visible = visible && c.pixels[view].has_value();
      }
      if (visible) correspondences.push_back(c);
    }
    const RelativeMotion motion = EstimateRelativeMotion(
        scene.rig, type, correspondences, RelativeMotionOptions());
    EXPECT_FALSE(motion.success) << ViewTypeName(type);
    EXPECT_NE(motion.failure_reason.find("degenerate geometry"),
              std::string::npos)
        << ViewTypeName(type) << ": " << motion.failure_reason;
  }
}

TEST(RelativeMotion, RepeatedSinglePointFails) {
  std::mt19937 rng(651);
  Scene scene;
  scene.left_j_from_left_i = RandomStationMotion(&rng);
  for (ViewType type : AllViewTypes()) {
    const std::vector<StationCorrespondence> correspondences(
        30, RandomCorrespondence(scene, type, 0, 0, &rng));
    const RelativeMotion motion = EstimateRelativeMotion(
        scene.rig, type, correspondences, RelativeMotionOptions());
    EXPECT_FALSE(motion.success) << ViewTypeName(type);
    EXPECT_EQ(motion.failure_reason,
              "degenerate geometry: the triangulated points are collinear")
        << ViewTypeName(type);
  }
}

// Two stations at the same pose: view k sees what view i sees. The 3-view
// triangulation uses the stereo pair, so the motion (identity) is found.
TEST(RelativeMotion, IdenticalStationsGiveIdentity) {
  std::mt19937 rng(701);
  Scene scene;  // left_j_from_left_i = identity
  for (ViewType type : AllViewTypes()) {
    const RelativeMotion motion = EstimateRelativeMotion(
        scene.rig, type, RandomCorrespondences(scene, type, 50, 0, 0, &rng),
        RelativeMotionOptions());
    ASSERT_TRUE(motion.success)
        << ViewTypeName(type) << ": " << motion.failure_reason;
    EXPECT_LT(RotationAngleDeg(motion.left_j_from_left_i.rotation),
              /*max_rotation_error_deg=*/1e-6)
        << ViewTypeName(type);
    EXPECT_LT(motion.left_j_from_left_i.translation.norm(),
              /*max_translation_error_m=*/1e-6)
        << ViewTypeName(type);
  }
}

TEST(RelativeMotion, NonFinitePixelsFail) {
  std::mt19937 rng(801);
  Scene scene;
  scene.left_j_from_left_i = RandomStationMotion(&rng);
  for (ViewType type : AllViewTypes()) {
    std::vector<StationCorrespondence> correspondences =
        RandomCorrespondences(scene, type, 40, 0, 0, &rng);
    const int view = type == ViewType::kJKL ? 1 : 0;
    correspondences[5].pixels[view]->x() =
        std::numeric_limits<double>::quiet_NaN();
    const RelativeMotion motion = EstimateRelativeMotion(
        scene.rig, type, correspondences, RelativeMotionOptions());
    EXPECT_FALSE(motion.success);
    EXPECT_EQ(motion.failure_reason,
              "non-finite pixel in correspondence 5 of type " +
                  ViewTypeName(type) + ", view " + std::to_string(view));
  }
}

TEST(RelativeMotion, InvalidRigFails) {
  std::mt19937 rng(901);
  Scene scene;
  scene.left_j_from_left_i = RandomStationMotion(&rng);
  const std::vector<StationCorrespondence> correspondences =
      RandomCorrespondences(scene, ViewType::kIJK, 40, 0, 0, &rng);
  StereoRig no_baseline = scene.rig;
  no_baseline.right_from_left.translation.setZero();
  RelativeMotion motion = EstimateRelativeMotion(
      no_baseline, ViewType::kIJK, correspondences, RelativeMotionOptions());
  EXPECT_FALSE(motion.success);
  EXPECT_EQ(motion.failure_reason, "invalid rig: zero stereo baseline");

  StereoRig bad_camera = scene.rig;
  bad_camera.right.params.pop_back();
  motion = EstimateRelativeMotion(bad_camera, ViewType::kIJK, correspondences,
                                  RelativeMotionOptions());
  EXPECT_FALSE(motion.success);
  EXPECT_EQ(motion.failure_reason,
            "invalid rig: the right camera has 3 parameters, expected 4");
}

TEST(RelativeMotion, WithoutRefinementStillAccurate) {
  std::mt19937 rng(1001);
  Scene scene;
  scene.left_j_from_left_i = RandomStationMotion(&rng);
  RelativeMotionOptions options;
  options.refine = false;
  for (ViewType type : AllViewTypes()) {
    const RelativeMotion motion = EstimateRelativeMotion(
        scene.rig, type, RandomCorrespondences(scene, type, 60, 0, 0, &rng),
        options);
    ASSERT_TRUE(motion.success) << motion.failure_reason;
    EXPECT_EQ(motion.num_inliers, 60);
    EXPECT_LT(RotationErrorDeg(motion.left_j_from_left_i,
                               scene.left_j_from_left_i),
              /*max_rotation_error_deg=*/1e-6);
  }
}

TEST(RelativeMotion, ViewTypeNamesAreTheCsvContract) {
  std::vector<std::string> names;
  for (ViewType type : AllViewTypes()) names.push_back(ViewTypeName(type));
  EXPECT_EQ(names, std::vector<std::string>(std::begin(kTypeNames),
                                            std::end(kTypeNames)));
  StationCorrespondence c;
  c.pixels[1] = c.pixels[2] = c.pixels[3] = Eigen::Vector2d(1, 1);
  EXPECT_EQ(ViewTypeOf(c), ViewType::kJKL);
  c.pixels[0] = Eigen::Vector2d(1, 1);
  EXPECT_EQ(ViewTypeOf(c), ViewType::kFourView);
  c.pixels[1].reset();
  c.pixels[2].reset();
  EXPECT_EQ(ViewTypeOf(c), std::nullopt);
}

TEST(RelativeMotion, OptionsCheckRejectsBadValues) {
  std::string error;
  EXPECT_TRUE(RelativeMotionOptions().Check(&error)) << error;
  const auto expect_rejected = [](RelativeMotionOptions options,
                                  const std::string& field) {
    std::string message;
    EXPECT_FALSE(options.Check(&message)) << field;
    EXPECT_NE(message.find(field), std::string::npos) << message;
    EXPECT_THROW(EstimateRelativeMotion(MakeRig(), ViewType::kIJK, {}, options),
                 std::invalid_argument);
  };
  RelativeMotionOptions options;
  options.max_reprojection_error_px = 0;
  expect_rejected(options, "max_reprojection_error_px");
  options = RelativeMotionOptions();
  options.max_reprojection_error_px = std::numeric_limits<double>::quiet_NaN();
  expect_rejected(options, "max_reprojection_error_px");
  options = RelativeMotionOptions();
  options.max_ransac_iterations = 0;
  expect_rejected(options, "max_ransac_iterations");
  options = RelativeMotionOptions();
  options.ransac_confidence = 1.0;
  expect_rejected(options, "ransac_confidence");
  options = RelativeMotionOptions();
  options.min_num_inliers = 2;
  expect_rejected(options, "min_num_inliers");
  options = RelativeMotionOptions();
  options.min_triangulation_angle_deg = -1;
  expect_rejected(options, "min_triangulation_angle_deg");
}

}  // namespace
}  // namespace colmap_lidar
