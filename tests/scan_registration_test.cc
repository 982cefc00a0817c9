#include "lidar/scan_registration.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "tests/scan_scenes.h"

namespace colmap_lidar {
namespace {

using test::Box;
using test::Pose;
using test::RandomRoom;
using test::Scene;
using test::ScanOf;

// Two stations in one room: the target sensor 1.6 m above the floor at the
// world origin (heading `heading_deg`), the source at
// world_from_target * target_from_source.
struct StationPair {
  std::vector<Eigen::Vector3d> target, source;
  Rigid3d target_from_source;  // the truth
};

StationPair TwoStations(const Scene& scene, double heading_deg, const Rigid3d& target_from_source,
                        unsigned seed, int rings = 32, int azimuths = 900) {
  const Rigid3d world_from_target = Pose(heading_deg, 0, 0, Eigen::Vector3d(0, 0, 1.6));
  const Rigid3d world_from_source = world_from_target * target_from_source;
  // 25 m of range, 1.5 cm of range noise.
  return {ScanOf(scene, world_from_target, rings, azimuths, 25, 0.015, seed),
          ScanOf(scene, world_from_source, rings, azimuths, 25, 0.015, seed + 1000),
          target_from_source};
}

// A lone flat wall (face y = 0) and the ground outdoors; the target sensor
// 5 m in front of the wall, the source 1.4 m along it, both heading 90
// degrees (so the wall runs along the sensors' y), 1.6 m up.
StationPair LoneWallStations() {
  const std::vector<Box> solids = {
      {Eigen::Vector3d(-40, -30, -0.5), Eigen::Vector3d(50, 10, 0)},  // ground
      {Eigen::Vector3d(-40, 0, 0), Eigen::Vector3d(50, 1, 8)}};       // the wall
  const Rigid3d world_from_target = Pose(90, 0, 0, Eigen::Vector3d(0, -5, 1.6));
  const Rigid3d world_from_source = Pose(90, 0, 0, Eigen::Vector3d(1.4, -5, 1.6));
  return {test::ScanOfSolids(solids, world_from_target, 32, 900, 25, 0.015, 1),
          test::ScanOfSolids(solids, world_from_source, 32, 900, 25, 0.015, 2),
          world_from_target.Inverse() * world_from_source};
}

double TranslationError(const Rigid3d& a, const Rigid3d& b) {
  return (a.translation - b.translation).norm();
}

TEST(ScanRegistration, TwoStationsInARoomAreRegisteredFromIdentity) {
  struct Case {
    unsigned seed;
    double heading_deg;
    Rigid3d target_from_source;
  };
  // 1.5-3 m and 10-25 degrees of yaw apart, with a little roll, pitch and
  // height so that all six degrees of freedom are tested.
  const Case cases[] = {
      {1, 0, Pose(10, 0, 0, Eigen::Vector3d(1.5, 0.2, 0))},
      {2, 70, Pose(-18, 1.5, -1, Eigen::Vector3d(-1.2, 1.8, 0.1))},
      {3, -120, Pose(25, -1, 2, Eigen::Vector3d(2.4, -1.6, -0.05))},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE("seed " + std::to_string(c.seed));
    const StationPair pair = TwoStations(RandomRoom(c.seed), c.heading_deg, c.target_from_source,
                                         c.seed);
    const ScanRegistration result =
        RegisterScans(pair.target, pair.source, Rigid3d(), ScanRegistrationOptions());
    EXPECT_TRUE(result.success) << result.failure;
    EXPECT_EQ(result.failure, "");
    EXPECT_LT(TranslationError(result.target_from_source, pair.target_from_source), 0.05);
    EXPECT_LT(RotationDistanceDeg(result.target_from_source.rotation,
                                  pair.target_from_source.rotation),
              1.0);
    EXPECT_GT(result.inlier_fraction, 0.5);
    // The noise (1.5 cm, less after averaging in a voxel) and the voxels'
    // sampling (centroids 0.2 m apart on a surface) bound the inliers' distance.
    EXPECT_GT(result.rmse_m, 0);
    EXPECT_LT(result.rmse_m, 0.15);
    EXPECT_GT(result.num_source_points, 1000);
    EXPECT_GT(result.num_target_points, 1000);
    EXPECT_GE(result.num_iterations, 1);
  }
}

// The covariance at the optimum against the scatter of the result: 12 noise
// draws of two stations in one room, registered from the truth. The squared
// Mahalanobis distance of the truth from the result never exceeds the 99.9%
// quantile of chi-square with 6 degrees of freedom, and its mean lies between
// a twelfth of chi-square's (6) and chi-square's: the covariance covers the
// error, a little wide (the mean was 1.6), not absurdly so.
TEST(ScanRegistration, TheCovarianceAtTheOptimumCoversTheErrorOfTheResult) {
  const Rigid3d truth = Pose(10, 0, 0, Eigen::Vector3d(1.5, 0.2, 0));
  double mean = 0, largest = 0;
  for (unsigned seed = 1; seed <= 12; ++seed) {
    const StationPair pair = TwoStations(RandomRoom(3), 0, truth, 100 * seed);
    const ScanRegistration result =
        RegisterScans(pair.target, pair.source, truth, ScanRegistrationOptions());
    ASSERT_TRUE(result.success) << result.failure;
    EXPECT_GT(result.num_plane_residuals, 1000);
    const Vector6d delta = Log(truth * result.target_from_source.Inverse());
    const double distance_sq = delta.dot(result.covariance.ldlt().solve(delta));
    mean += distance_sq / 12;
    largest = std::max(largest, distance_sq);
  }
  std::cout << "mean squared Mahalanobis distance " << mean << ", largest " << largest << "\n";
  EXPECT_LT(largest, /*chi_square_6_at_0_999=*/22.46);
  EXPECT_LT(mean, /*chi_square_6_mean=*/6.0);
  EXPECT_GT(mean, /*a_twelfth_of_it=*/0.5);
}

// A caller may keep its scans thinned: thinned points thin to themselves and
// register exactly as the raw scans do.
TEST(ScanRegistration, ThinnedScansRegisterAsTheRawOnes) {
  const Rigid3d truth = Pose(10, 0, 0, Eigen::Vector3d(1.5, 0.2, 0));
  const StationPair pair = TwoStations(RandomRoom(6), 0, truth, 6);
  const ScanRegistrationOptions options;
  const std::vector<Eigen::Vector3d> target = ThinnedForRegistration(pair.target, options);
  const std::vector<Eigen::Vector3d> source = ThinnedForRegistration(pair.source, options);
  EXPECT_LT(target.size(), pair.target.size() / 2);  // 35% here, indoors at 25 m
  EXPECT_EQ(ThinnedForRegistration(target, options), target);
  const ScanRegistration raw = RegisterScans(pair.target, pair.source, Rigid3d(), options);
  const ScanRegistration thinned = RegisterScans(target, source, Rigid3d(), options);
  ASSERT_TRUE(raw.success) << raw.failure;
  EXPECT_EQ(thinned.target_from_source.ToParams(), raw.target_from_source.ToParams());
  EXPECT_EQ(thinned.covariance, raw.covariance);
  EXPECT_EQ(thinned.inlier_fraction, raw.inlier_fraction);
}

// A lone flat wall and the ground fix everything but the shift along the
// wall: the covariance says so (kUnconstrainedVariance there), however the
// normals' fitting noise tilts the local planes.
TEST(ScanRegistration, AlongALoneWallTheShiftIsUnconstrained) {
  const StationPair pair = LoneWallStations();
  const ScanRegistration result =
      RegisterScans(pair.target, pair.source, Rigid3d(), ScanRegistrationOptions());
  ASSERT_TRUE(result.success) << result.failure;
  // The wall runs along the sensor's y at a heading of 90 degrees.
  EXPECT_NEAR(result.covariance(1, 1), kUnconstrainedVariance, 0.01 * kUnconstrainedVariance);
  EXPECT_LT(std::sqrt(result.covariance(0, 0)), /*max_sigma_across_the_wall_m=*/0.01);
  EXPECT_LT(std::sqrt(result.covariance(2, 2)), /*max_sigma_up_m=*/0.01);
  for (int k = 3; k < 6; ++k) {
    EXPECT_LT(std::sqrt(result.covariance(k, k)) * 180 / M_PI, /*max_sigma_deg=*/0.5) << k;
  }
}

TEST(ScanRegistration, RestartsAlongALoneWallSpreadAlongItAndNowhereElse) {
  const StationPair pair = LoneWallStations();
  const ScanRegistration result = RegisterScansWithRestarts(
      pair.target, pair.source, Rigid3d(), ScanRegistrationOptions(), RegistrationRestarts(), 2);
  ASSERT_TRUE(result.success) << result.failure;
  EXPECT_EQ(result.num_restarts, 6);
  EXPECT_EQ(result.num_restarts_registered, 6);
  // The wall runs along the sensor's y: the restarts moved along it stop
  // anywhere (the footprints' edges pull a little); those moved across it,
  // and turned, come back.
  EXPECT_GT(std::sqrt(result.restart_scatter(1, 1)), /*along_the_wall_m=*/0.3);
  EXPECT_LT(std::sqrt(result.restart_scatter(0, 0)), /*across_the_wall_m=*/0.01);
  EXPECT_LT(std::sqrt(result.restart_scatter(2, 2)), /*up_m=*/0.01);
  for (int k = 3; k < 6; ++k) {
    EXPECT_LT(std::sqrt(result.restart_scatter(k, k)) * 180 / M_PI, /*deg=*/0.5) << k;
  }
  EXPECT_EQ(result.restart_offsets.size(), 6u);
}

// 60 degrees and 4 m from identity: beyond the coarse pass's reach, GICP
// stops at one of several optima (the walls of a room matched to the wrong
// walls), and the restarts at others, metres and degrees apart: each is
// reported, for the caller to judge against the Hessian.
TEST(ScanRegistration, OutOfReachTheRestartsStopAtOtherOptimaAndSaySo) {
  const Rigid3d truth = Pose(60, 0, 0, Eigen::Vector3d(3, -2.6, 0));
  const StationPair pair = TwoStations(RandomRoom(5), 20, truth, 5);
  const ScanRegistration result = RegisterScansWithRestarts(
      pair.target, pair.source, Rigid3d(), ScanRegistrationOptions(), RegistrationRestarts(), 2);
  ASSERT_TRUE(result.success) << result.failure;
  EXPECT_GT(TranslationError(result.target_from_source, truth), 0.5);
  ASSERT_EQ(static_cast<int>(result.restart_offsets.size()), result.num_restarts_registered);
  double farthest_m = 0;
  for (const Vector6d& d : result.restart_offsets) farthest_m = std::max(farthest_m, d.head<3>().norm());
  std::cout << "farthest restart: " << farthest_m << " m\n";
  EXPECT_GT(farthest_m, 1.0);
}

TEST(ScanRegistration, InARoomEveryRestartComesBackAndTheResultIsTheGuesssOwn) {
  const Rigid3d truth = Pose(10, 0, 0, Eigen::Vector3d(1.5, 0.2, 0));
  const StationPair pair = TwoStations(RandomRoom(6), 0, truth, 6);
  const ScanRegistrationOptions options;
  const ScanRegistration plain = RegisterScans(pair.target, pair.source, Rigid3d(), options);
  const ScanRegistration restarted = RegisterScansWithRestarts(
      pair.target, pair.source, Rigid3d(), options, RegistrationRestarts(), 2);
  ASSERT_TRUE(plain.success) << plain.failure;
  ASSERT_TRUE(restarted.success) << restarted.failure;
  EXPECT_EQ(restarted.num_restarts_registered, 6);
  EXPECT_EQ(restarted.target_from_source.translation, plain.target_from_source.translation);
  EXPECT_LT(TranslationError(restarted.target_from_source, truth), 0.01);
  // Every restart within 2 mm and 0.05 degrees of the guess's result.
  EXPECT_LT(std::sqrt(restarted.restart_scatter.topLeftCorner<3, 3>().trace()), 0.002);
  EXPECT_LT(std::sqrt(restarted.restart_scatter.bottomRightCorner<3, 3>().trace()) * 180 / M_PI,
            0.05);
  EXPECT_TRUE(restarted.covariance.isApprox(plain.covariance + restarted.restart_scatter, 1e-9));
}

TEST(ScanRegistration, AScanRegisteredOntoItselfIsTheIdentityWithEveryPointAnInlier) {
  const StationPair pair = TwoStations(RandomRoom(4), 0, Rigid3d(), 4);
  const ScanRegistration result =
      RegisterScans(pair.target, pair.target, Rigid3d(), ScanRegistrationOptions());
  EXPECT_TRUE(result.success) << result.failure;
  EXPECT_LT(result.target_from_source.translation.norm(), 1e-3);
  EXPECT_LT(RotationAngleDeg(result.target_from_source.rotation), 0.01);
  EXPECT_EQ(result.inlier_fraction, 1.0);
  EXPECT_LT(result.rmse_m, 1e-3);
  EXPECT_EQ(result.num_source_points, result.num_target_points);
}

TEST(ScanRegistration, AMotionOutOfReachFromIdentityIsFoundFromAGuessNearIt) {
  // 60 degrees and 4 m: beyond the coarse pass's reach. From identity GICP
  // ends 90 degrees off, with an inlier fraction of 0.39 that passes the
  // default check (see ScanRegistrationOptions::min_inlier_fraction).
  const Rigid3d truth = Pose(60, 0, 0, Eigen::Vector3d(3, -2.6, 0));
  const StationPair pair = TwoStations(RandomRoom(5), 20, truth, 5);
  // A guess 0.5 m and 5 degrees off.
  const Rigid3d guess = truth * Pose(5, 0, 0, Eigen::Vector3d(0.3, 0.4, 0));
  const ScanRegistration result =
      RegisterScans(pair.target, pair.source, guess, ScanRegistrationOptions());
  EXPECT_TRUE(result.success) << result.failure;
  EXPECT_LT(TranslationError(result.target_from_source, truth), 0.05);
  EXPECT_LT(RotationDistanceDeg(result.target_from_source.rotation, truth.rotation), 1.0);
  EXPECT_GT(result.inlier_fraction, 0.5);
}

TEST(ScanRegistration, ScansOfTwoDifferentRoomsFailOnTheirInlierFraction) {
  // Floor, ceiling and walls of one room laid on another's still give
  // inliers: 0.10-0.13 for these seeds, 0.28 for seed 6 (not used: too near
  // the threshold to assert). Correct registrations here give 0.74-0.84.
  for (const unsigned seed : {7u, 8u, 12u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const StationPair one = TwoStations(RandomRoom(seed), 0, Rigid3d(), seed);
    const StationPair other = TwoStations(RandomRoom(seed + 100), 40, Rigid3d(), seed + 100);
    const ScanRegistration result =
        RegisterScans(one.target, other.source, Rigid3d(), ScanRegistrationOptions());
    EXPECT_FALSE(result.success);
    EXPECT_LT(result.inlier_fraction, 0.2);
    EXPECT_EQ(result.failure.rfind("inlier fraction", 0), 0u) << result.failure;
  }
}

TEST(ScanRegistration, AGuessTwentyMetresOffFails) {
  const Rigid3d truth = Pose(10, 0, 0, Eigen::Vector3d(1.5, 0.5, 0));
  const StationPair pair = TwoStations(RandomRoom(9), 0, truth, 9);
  auto shifted = [&truth](const Eigen::Vector3d& offset) {
    return Rigid3d(Eigen::Quaterniond::Identity(), offset) * truth;
  };
  // Along the room (x, 28 m long): the source's walls, floor and ceiling
  // still meet the target's, GICP slides to a wrong place, and few points
  // agree there (0.16).
  const ScanRegistration along =
      RegisterScans(pair.target, pair.source, shifted(Eigen::Vector3d(20, 0, 0)),
                    ScanRegistrationOptions());
  EXPECT_FALSE(along.success);
  EXPECT_LT(along.inlier_fraction, 0.2);
  EXPECT_EQ(along.failure.rfind("inlier fraction", 0), 0u) << along.failure;
  // Across it (y, 15 m wide): no source point comes within 3 m of a target
  // point, GICP does not start, and the guess is returned as it was.
  const Rigid3d across_guess = shifted(Eigen::Vector3d(0, 20, 0));
  const ScanRegistration across =
      RegisterScans(pair.target, pair.source, across_guess, ScanRegistrationOptions());
  EXPECT_FALSE(across.success);
  EXPECT_EQ(across.failure.rfind("GICP did not converge", 0), 0u) << across.failure;
  EXPECT_EQ(across.target_from_source.translation, across_guess.translation);
  EXPECT_EQ(across.target_from_source.rotation.coeffs(), across_guess.rotation.coeffs());
  EXPECT_EQ(across.inlier_fraction, 0);
}

// `n` points (0.4 i + 0.1, 1.1, 1.1): each in the middle of its own 0.2 m
// voxel, [0.4 i, 0.4 i + 0.2) x [1, 1.2)^2.
std::vector<Eigen::Vector3d> PointsInSeparateVoxels(int n) {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < n; ++i) points.emplace_back(0.4 * i + 0.1, 1.1, 1.1);
  return points;
}

TEST(ScanRegistration, ThinningKeepsOneCentroidPerVoxelWithinRange) {
  // 50 voxels of 8 points each, the corners of a 2 cm cube around each point
  // of PointsInSeparateVoxels, plus points beyond max_range and non-finite
  // ones.
  std::vector<Eigen::Vector3d> points;
  for (const Eigen::Vector3d& center : PointsInSeparateVoxels(50)) {
    for (int corner = 0; corner < 8; ++corner) {
      points.push_back(center + 0.01 * Eigen::Vector3d(corner & 1 ? 1 : -1, corner & 2 ? 1 : -1,
                                                       corner & 4 ? 1 : -1));
    }
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  points.emplace_back(41, 0, 0);  // beyond the default 40 m
  points.emplace_back(nan, 0, 0);
  points.emplace_back(0, inf, 0);
  const ScanRegistration result =
      RegisterScans(points, points, Rigid3d(), ScanRegistrationOptions());
  EXPECT_EQ(result.num_target_points, 50);
  EXPECT_EQ(result.num_source_points, 50);
}

TEST(ScanRegistration, EmptyNanOnlyAndTinyScansFailWithTooFewPoints) {
  const std::vector<Eigen::Vector3d> room = TwoStations(RandomRoom(10), 0, Rigid3d(), 10).target;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<Eigen::Vector3d> nans(1000, Eigen::Vector3d(nan, nan, nan));
  const std::vector<std::vector<Eigen::Vector3d>> too_few = {
      {}, nans, PointsInSeparateVoxels(10), PointsInSeparateVoxels(29)};
  for (const std::vector<Eigen::Vector3d>& scan : too_few) {
    SCOPED_TRACE(std::to_string(scan.size()) + " points");
    for (const bool scan_is_target : {true, false}) {
      const ScanRegistration result =
          scan_is_target ? RegisterScans(scan, room, Rigid3d(), ScanRegistrationOptions())
                         : RegisterScans(room, scan, Rigid3d(), ScanRegistrationOptions());
      EXPECT_FALSE(result.success);
      EXPECT_EQ(result.failure.rfind("too few points", 0), 0u) << result.failure;
      EXPECT_EQ(result.inlier_fraction, 0);
      EXPECT_LT(RotationAngleDeg(result.target_from_source.rotation), 1e-12);  // the guess
      EXPECT_EQ(result.target_from_source.translation, Eigen::Vector3d::Zero());
    }
  }
  // 30 voxels are enough to try (whatever the outcome on a line of points).
  const ScanRegistration thirty = RegisterScans(
      PointsInSeparateVoxels(30), PointsInSeparateVoxels(30), Rigid3d(), ScanRegistrationOptions());
  EXPECT_EQ(thirty.num_target_points, 30);
  EXPECT_EQ(thirty.failure.find("too few points"), std::string::npos) << thirty.failure;
}

TEST(ScanRegistration, ANonFiniteGuessFailsAndIsReturnedAsItWas) {
  const std::vector<Eigen::Vector3d> room = TwoStations(RandomRoom(10), 0, Rigid3d(), 10).target;
  const Rigid3d guess(Eigen::Quaterniond::Identity(),
                      Eigen::Vector3d(std::numeric_limits<double>::quiet_NaN(), 0, 0));
  const ScanRegistration result = RegisterScans(room, room, guess, ScanRegistrationOptions());
  EXPECT_FALSE(result.success);
  EXPECT_EQ(result.failure, "the initial target_from_source is not finite");
  EXPECT_TRUE(std::isnan(result.target_from_source.translation.x()));
}

TEST(ScanRegistration, BadRestartsThrowNamingTheSetting) {
  const std::vector<Eigen::Vector3d> points = PointsInSeparateVoxels(40);
  for (const auto& [name, restarts] :
       std::vector<std::pair<std::string, RegistrationRestarts>>{
           {"translation_m", {-1, 20}},
           {"translation_m", {std::numeric_limits<double>::infinity(), 20}},
           {"rotation_deg", {1.5, 190}},
           {"rotation_deg", {1.5, std::numeric_limits<double>::quiet_NaN()}}}) {
    std::string error;
    EXPECT_FALSE(restarts.Check(&error));
    EXPECT_NE(error.find(name), std::string::npos) << error;
    EXPECT_THROW(RegisterScansWithRestarts(points, points, Rigid3d(), ScanRegistrationOptions(),
                                           restarts, 1),
                 std::invalid_argument);
  }
  EXPECT_TRUE((RegistrationRestarts{0, 0}).Check(nullptr));
}

TEST(ScanRegistration, BadOptionsThrowNamingTheOption) {
  const std::vector<Eigen::Vector3d> points = PointsInSeparateVoxels(40);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<std::pair<std::string, ScanRegistrationOptions>> bad = [&] {
    std::vector<std::pair<std::string, ScanRegistrationOptions>> cases;
    auto with = [&cases](const std::string& name, auto change) {
      ScanRegistrationOptions options;
      change(options);
      cases.emplace_back(name, options);
    };
    with("voxel_size", [](auto& o) { o.voxel_size = 0; });
    with("voxel_size", [nan](auto& o) { o.voxel_size = nan; });
    with("max_range", [](auto& o) { o.max_range = -1; });
    with("max_correspondence_distance", [](auto& o) { o.max_correspondence_distance = 0; });
    with("coarse_correspondence_distance", [](auto& o) { o.coarse_correspondence_distance = 0.5; });
    with("max_iterations", [](auto& o) { o.max_iterations = 0; });
    with("inlier_distance", [](auto& o) {
      o.inlier_distance = std::numeric_limits<double>::infinity();
    });
    with("min_inlier_fraction", [](auto& o) { o.min_inlier_fraction = 0; });
    with("min_inlier_fraction", [](auto& o) { o.min_inlier_fraction = 1.01; });
    return cases;
  }();
  for (const auto& [name, options] : bad) {
    SCOPED_TRACE(name);
    std::string error;
    EXPECT_FALSE(options.Check(&error));
    EXPECT_NE(error.find(name), std::string::npos) << error;
    EXPECT_THROW(RegisterScans(points, points, Rigid3d(), options), std::invalid_argument);
  }
  ScanRegistrationOptions no_coarse_pass;
  no_coarse_pass.coarse_correspondence_distance = 0;
  EXPECT_TRUE(no_coarse_pass.Check(nullptr));
  EXPECT_TRUE(ScanRegistrationOptions().Check(nullptr));
}

}  // namespace
}  // namespace colmap_lidar
