// The joint bundle adjustment on hand-built problems with exact answers: a
// box-shaped room seen by a stereo rig and a LiDAR from several stations.
#include "sfm/joint_bundle_adjustment.h"

#include <iostream>

#include "sfm/joint_refinement.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

namespace colmap_lidar {
namespace {

double Deg(double rad) { return rad * 180.0 / M_PI; }
double Rad(double deg) { return deg * M_PI / 180.0; }

double RotationErrorDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return Deg(a.angularDistance(b));
}

struct Plane {
  Eigen::Vector3d point, normal, u, v;  // u, v span the plane
};

// A room 16 x 10 x 4 m: ground, four walls, a ceiling, and two slanted
// boards, so that every direction of translation and rotation is seen.
std::vector<Plane> Room() {
  auto plane = [](Eigen::Vector3d point, Eigen::Vector3d normal) {
    normal.normalize();
    Eigen::Vector3d u = normal.unitOrthogonal();
    return Plane{point, normal, u, normal.cross(u)};
  };
  return {plane({0, 0, 0}, {0, 0, 1}),      plane({0, 0, 4}, {0, 0, -1}),
          plane({8, 0, 0}, {-1, 0, 0}),     plane({-8, 0, 0}, {1, 0, 0}),
          plane({0, 5, 0}, {0, -1, 0}),     plane({0, -5, 0}, {0, 1, 0}),
          plane({3, 2, 1}, {-1, -1, 0.5}),  plane({-3, -2, 1}, {1, 0.7, 0.4})};
}

struct Scene {
  JointBundleProblem truth;
  JointBundleProblem start;
};

// Stations along a path (a turning one, or a straight corridor with no
// turn), visual points on the planes seen by both cameras, LiDAR key points
// of each scan on the planes of the neighbouring scans, and joint
// observations of the visual points on the planes of the stations that see
// them. The start is the truth with poses, points and lidar_from_rig
// perturbed.
Scene MakeScene(uint32_t seed, bool straight, int num_stations, double extrinsic_cm,
                double extrinsic_deg) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  std::uniform_real_distribution<double> uniform(-1, 1);
  const std::vector<Plane> room = Room();
  JointBundleProblem p;
  // Rig: x right, y down, z forward; looking along the path's heading,
  // turned towards the walls.
  for (int s = 0; s < num_stations; ++s) {
    const double heading = straight ? 0 : 0.35 * s;  // radians about the vertical
    const Eigen::Vector3d position(straight ? -5 + 1.0 * s : 3 * std::cos(0.35 * s) - 1,
                                   straight ? 0 : 2 * std::sin(0.35 * s), 1.5);
    Eigen::Matrix3d world_from_rig_rotation;
    // Rig z (forward) along the heading, y down.
    const Eigen::Vector3d forward(std::cos(heading), std::sin(heading), 0);
    const Eigen::Vector3d down(0, 0, -1);
    world_from_rig_rotation.col(2) = forward;
    world_from_rig_rotation.col(1) = down;
    world_from_rig_rotation.col(0) = down.cross(forward);
    const Rigid3d world_from_rig(Eigen::Quaterniond(world_from_rig_rotation), position);
    p.rig_from_world.push_back(world_from_rig.Inverse());
  }
  p.fixed_station = 0;
  p.right_from_left = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.4, 0, 0));
  Eigen::Matrix3d lidar_from_cam;
  lidar_from_cam << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  p.lidar_from_rig = Rigid3d(Eigen::Quaterniond(lidar_from_cam), Eigen::Vector3d(0.05, 0.2, -0.25));

  const double focal = 800;
  auto project = [&](const Rigid3d& cam_from_world, const Eigen::Vector3d& x,
                     Eigen::Vector2d* xy) {
    const Eigen::Vector3d c = cam_from_world * x;
    if (c.z() < 0.5 || std::abs(c.x() / c.z()) > 0.5 || std::abs(c.y() / c.z()) > 0.4) {
      return false;
    }
    *xy = c.head<2>() / c.z();
    return true;
  };
  // Visual points on the planes, kept when at least two stations see them
  // with both cameras.
  for (int attempt = 0; attempt < 6000 && p.points_in_world.size() < 600; ++attempt) {
    const Plane& plane = room[static_cast<size_t>(rng() % room.size())];
    const Eigen::Vector3d x = plane.point + 6 * uniform(rng) * plane.u + 6 * uniform(rng) * plane.v;
    if (std::abs(x.x()) > 8 || std::abs(x.y()) > 5 || x.z() < 0 || x.z() > 4) continue;
    std::vector<BundleCameraObservation> seen;
    std::vector<int> stations;
    for (int s = 0; s < num_stations; ++s) {
      const Rigid3d& left = p.rig_from_world[static_cast<size_t>(s)];
      Eigen::Vector2d xy_left, xy_right;
      if (project(left, x, &xy_left) && project(p.right_from_left * left, x, &xy_right)) {
        seen.push_back({s, false, p.points_in_world.size(), xy_left, focal});
        seen.push_back({s, true, p.points_in_world.size(), xy_right, focal});
        stations.push_back(s);
      }
    }
    if (stations.size() < 2) continue;
    for (const BundleCameraObservation& o : seen) p.camera.push_back(o);
    for (int s : stations) {
      const Rigid3d lidar_from_world = p.lidar_from_rig * p.rig_from_world[static_cast<size_t>(s)];
      p.joint.push_back({p.points_in_world.size(), s,
                         lidar_from_world * (x + 0.3 * uniform(rng) * plane.u +
                                             0.3 * uniform(rng) * plane.v),
                         lidar_from_world.rotation * plane.normal});
    }
    p.points_in_world.push_back(x);
  }
  // LiDAR key points: points of each plane, near station a, against the
  // planes of stations a +- 1, 2.
  for (int a = 0; a < num_stations; ++a) {
    const Rigid3d world_from_rig_a = p.rig_from_world[static_cast<size_t>(a)].Inverse();
    for (int k = 0; k < 80; ++k) {
      const Plane& plane = room[static_cast<size_t>(k) % room.size()];
      // Near the station: its foot on the plane, plus up to 3 m along it.
      const Eigen::Vector3d& station = world_from_rig_a.translation;
      const Eigen::Vector3d foot = station - plane.normal * plane.normal.dot(station - plane.point);
      const Eigen::Vector3d x = foot + 3 * uniform(rng) * plane.u + 3 * uniform(rng) * plane.v;
      for (int b : {a - 2, a - 1, a + 1, a + 2}) {
        if (b < 0 || b >= num_stations) continue;
        const Rigid3d lidar_a = p.lidar_from_rig * p.rig_from_world[static_cast<size_t>(a)];
        const Rigid3d lidar_b = p.lidar_from_rig * p.rig_from_world[static_cast<size_t>(b)];
        p.lidar.push_back({a, lidar_a * x, b,
                           lidar_b * (x + 0.2 * uniform(rng) * plane.u + 0.2 * uniform(rng) * plane.v),
                           lidar_b.rotation * plane.normal});
      }
    }
  }

  Scene scene{p, p};
  for (size_t s = 1; s < p.rig_from_world.size(); ++s) {
    Rigid3d& pose = scene.start.rig_from_world[s];
    pose.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(
                        Rad(0.3), Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized())) *
                    pose.rotation;
    pose.translation += 0.03 * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
  }
  for (Eigen::Vector3d& x : scene.start.points_in_world) {
    x += 0.02 * Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
  }
  const Eigen::Vector3d axis = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
  const Eigen::Vector3d shift = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
  scene.start.lidar_from_rig = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(Rad(extrinsic_deg), axis)) * p.lidar_from_rig.rotation,
      p.lidar_from_rig.translation + 0.01 * extrinsic_cm * shift);
  return scene;
}

double MaxStationError(const JointBundleProblem& a, const JointBundleProblem& b,
                       double* max_rotation_deg) {
  double worst = 0;
  *max_rotation_deg = 0;
  for (size_t s = 0; s < a.rig_from_world.size(); ++s) {
    const Rigid3d& x = a.rig_from_world[s];
    const Rigid3d& y = b.rig_from_world[s];
    worst = std::max(worst, (x.Inverse().translation - y.Inverse().translation).norm());
    *max_rotation_deg = std::max(*max_rotation_deg, RotationErrorDeg(x.rotation, y.rotation));
  }
  return worst;
}

// From poses 3 cm / 0.3 deg off and an extrinsic 5 cm / 2 deg off, exact
// observations bring everything back to the truth.
TEST(JointBundle, ExactObservationsRecoverPosesPointsAndTheExtrinsic) {
  for (uint32_t seed : {1u, 2u, 3u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    Scene scene = MakeScene(seed, false, 8, 5, 2);
    ASSERT_GT(scene.truth.points_in_world.size(), 150u);
    ASSERT_GT(scene.truth.lidar.size(), 1000u);
    const JointBundleStats before = ComputeJointBundleStats(scene.start);
    EXPECT_GT(before.camera.rms, 5.0);
    EXPECT_GT(before.joint.rms, 0.02);
    JointBundleOptions options;
    options.max_num_iterations = 100;
    const JointBundleSummary summary = SolveJointBundle(&scene.start, options);
    EXPECT_LT(summary.final_cost, 1e-6 * summary.initial_cost) << summary.report;
    double rotation_deg = 0;
    EXPECT_LT(MaxStationError(scene.start, scene.truth, &rotation_deg), 1e-4);
    EXPECT_LT(rotation_deg, 1e-3);
    EXPECT_LT((scene.start.lidar_from_rig.translation - scene.truth.lidar_from_rig.translation)
                  .norm(), 1e-4);
    EXPECT_LT(RotationErrorDeg(scene.start.lidar_from_rig.rotation,
                               scene.truth.lidar_from_rig.rotation), 1e-3);
    const JointBundleStats after = ComputeJointBundleStats(scene.start);
    EXPECT_LT(after.camera.rms, 1e-3);
    EXPECT_LT(after.lidar.rms, 1e-5);
    EXPECT_LT(after.joint.rms, 1e-5);
  }
}

// Stations on a straight line, no turn: LiDAR-to-LiDAR residuals only see
// lidar_from_rig * rig_from_world, so the extrinsic's rotation is not
// constrained (hand-eye calibration needs turns). Joint observations tie
// the visual points, in the rig's frame, to the LiDAR's planes and fix it.
TEST(JointBundle, OnAStraightPathOnlyJointObservationsFixTheExtrinsic) {
  for (uint32_t seed : {4u, 5u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    Scene with = MakeScene(seed, true, 8, 5, 2);
    // The start turned by 2 degrees about the path (the LiDAR's x axis here),
    // the rotation the LiDAR alone cannot see.
    with.start.lidar_from_rig.rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(Rad(2), Eigen::Vector3d::UnitX())) *
        with.truth.lidar_from_rig.rotation;
    Scene without = with;
    JointBundleOptions options;
    options.max_num_iterations = 100;
    SolveJointBundle(&with.start, options);
    options.use_joint = false;
    SolveJointBundle(&without.start, options);
    const double with_deg = RotationErrorDeg(with.start.lidar_from_rig.rotation,
                                             with.truth.lidar_from_rig.rotation);
    const double without_deg = RotationErrorDeg(without.start.lidar_from_rig.rotation,
                                                 without.truth.lidar_from_rig.rotation);
    const double with_m = (with.start.lidar_from_rig.translation -
                           with.truth.lidar_from_rig.translation).norm();
    const double without_m = (without.start.lidar_from_rig.translation -
                              without.truth.lidar_from_rig.translation).norm();
    EXPECT_LT(with_deg, 1e-3);
    EXPECT_LT(with_m, 1e-4);
    EXPECT_GT(without_deg, 1.5) << "the straight path should leave the rotation free";
    EXPECT_GT(without_m, 10 * with_m);
  }
}

// Gross errors among the observations are removed by the thresholds (4 px,
// 0.1 m), and the re-solve is then as exact as without them.
TEST(JointBundle, OutliersBeyondTheThresholdsAreRemovedAndTheResolveIsExact) {
  Scene scene = MakeScene(6, false, 8, 5, 2);
  std::mt19937 rng(11);
  size_t bad_camera = 0, bad_lidar = 0, bad_joint = 0;
  for (size_t k = 0; k < scene.start.camera.size(); k += 37, ++bad_camera) {
    scene.start.camera[k].xy += Eigen::Vector2d(30.0, -20.0) / scene.start.camera[k].focal_px;
  }
  for (size_t k = 0; k < scene.start.lidar.size(); k += 41, ++bad_lidar) {
    scene.start.lidar[k].point_in_lidar_a += 0.6 * scene.start.lidar[k].plane_normal_in_lidar_b;
  }
  for (size_t k = 0; k < scene.start.joint.size(); k += 23, ++bad_joint) {
    scene.start.joint[k].plane_center_in_lidar += 0.5 * scene.start.joint[k].plane_normal_in_lidar;
  }
  const size_t num_camera = scene.start.camera.size();
  JointBundleOptions options;
  options.max_num_iterations = 100;
  SolveJointBundle(&scene.start, options);  // Huber keeps the outliers from pulling much
  const OutlierCounts removed = RemoveJointBundleOutliers(&scene.start, options);
  // Every gross error is caught; a camera observation of a point left with
  // one image goes too.
  EXPECT_GE(removed.camera, bad_camera);
  EXPECT_LE(removed.camera, bad_camera + 2 * removed.points);
  EXPECT_EQ(removed.lidar, bad_lidar);
  EXPECT_GE(removed.joint, bad_joint);
  EXPECT_EQ(scene.start.camera.size(), num_camera - removed.camera);
  SolveJointBundle(&scene.start, options);
  double rotation_deg = 0;
  EXPECT_LT(MaxStationError(scene.start, scene.truth, &rotation_deg), 1e-4);
  EXPECT_LT(rotation_deg, 1e-3);
  EXPECT_LT(RotationErrorDeg(scene.start.lidar_from_rig.rotation,
                             scene.truth.lidar_from_rig.rotation), 1e-3);
  const JointBundleStats after = ComputeJointBundleStats(scene.start);
  EXPECT_LT(after.camera.rms, 1e-3);
  EXPECT_LT(after.lidar.rms, 1e-5);
}

// The right camera of the rig.json turned by a twentieth of a degree (a
// 0.7 px disparity offset here; KITTI's calibration has about 0.3 px): with
// the LiDAR's metric depth its rotation is refined back to the truth and the
// stations with it; held as given, the error stays in the poses. Without
// LiDAR residuals the rotation is left as given.
TEST(JointBundle, ARightCameraTurnedInTheRigIsTurnedBackThroughTheLidar) {
  for (uint32_t seed : {8u, 9u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    Scene refined = MakeScene(seed, false, 8, 0, 0);
    const Eigen::Vector3d right_center = refined.truth.right_from_left.Inverse().translation;
    const Eigen::Quaterniond turned =
        Eigen::Quaterniond(Eigen::AngleAxisd(Rad(0.05), Eigen::Vector3d::UnitY())) *
        Eigen::Quaterniond(Eigen::AngleAxisd(Rad(0.03), Eigen::Vector3d::UnitX())) *
        refined.truth.right_from_left.rotation;
    refined.start.right_from_left = Rigid3d(turned, -(turned * right_center));
    Scene held = refined;
    Scene no_lidar = refined;
    JointBundleOptions options;
    options.max_num_iterations = 100;
    SolveJointBundle(&refined.start, options);
    options.refine_right_from_left_rotation = false;
    SolveJointBundle(&held.start, options);
    options = JointBundleOptions();
    options.use_lidar = false;
    options.use_joint = false;
    SolveJointBundle(&no_lidar.start, options);

    EXPECT_LT(RotationErrorDeg(refined.start.right_from_left.rotation,
                               refined.truth.right_from_left.rotation), 1e-4);
    // Turned in place: the baseline is the given one.
    EXPECT_LT((refined.start.right_from_left.Inverse().translation - right_center).norm(), 1e-12);
    double refined_deg = 0, held_deg = 0;
    const double refined_m = MaxStationError(refined.start, refined.truth, &refined_deg);
    const double held_m = MaxStationError(held.start, held.truth, &held_deg);
    EXPECT_LT(refined_m, 1e-4);
    EXPECT_LT(refined_deg, 1e-3);
    EXPECT_GT(held_m, 20 * refined_m) << "held, the turned camera should bias the poses";
    EXPECT_LT(RotationErrorDeg(held.start.right_from_left.rotation, turned), 1e-12);
    EXPECT_LT(RotationErrorDeg(no_lidar.start.right_from_left.rotation, turned), 1e-12);
  }
}

TEST(JointBundle, BadOptionsAndIndicesAreRefused) {
  Scene scene = MakeScene(7, false, 4, 0, 0);
  JointBundleOptions options;
  std::string error;
  options.camera_sigma_px = 0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_NE(error.find("sigma"), std::string::npos) << error;
  EXPECT_THROW(SolveJointBundle(&scene.start, options), std::invalid_argument);
  options = JointBundleOptions();
  options.min_point_observations = 1;
  EXPECT_FALSE(options.Check(&error));
  options = JointBundleOptions();
  JointBundleProblem bad = scene.start;
  bad.lidar.front().station_b = bad.lidar.front().station_a;
  EXPECT_THROW(SolveJointBundle(&bad, options), std::invalid_argument);
  bad = scene.start;
  bad.camera.front().point = bad.points_in_world.size();
  EXPECT_THROW(SolveJointBundle(&bad, options), std::invalid_argument);
  bad = scene.start;
  bad.fixed_station = 99;
  EXPECT_THROW(SolveJointBundle(&bad, options), std::invalid_argument);
}

}  // namespace
}  // namespace colmap_lidar

namespace colmap_lidar {
namespace {

// On a path with no turn the LiDAR-to-LiDAR residuals alone do not see the
// extrinsic's rotation about the path nor its translation (every scan moves
// alike): the estimate finds those directions unobserved, they stay at the
// given value to the micrometre, and the rest is refined. With the joint
// observations every direction is observed and the truth comes back.
TEST(ExtrinsicObservability, OnAPathWithNoTurnTheUnobservableDirectionsStayAtTheGivenValue) {
  const double kRatio = JointRefinementOptions().min_extrinsic_information_ratio;
  for (uint32_t seed : {4u, 5u, 9u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    Scene scene = MakeScene(seed, true, 8, 5, 2);
    JointBundleOptions options;
    options.max_num_iterations = 100;
    options.use_joint = false;
    JointBundleProblem lidar_only = scene.start;
    ExtrinsicPrior prior;
    prior.lidar_from_rig = scene.start.lidar_from_rig;
    lidar_only.extrinsic_prior = prior;
    ExtrinsicObservability observability = EstimateExtrinsicObservability(lidar_only, options);
    ASSERT_TRUE(observability.estimated) << observability.reason;
    DecideObservedDirections(prior.Information(), kRatio, &observability);
    for (const Vector6d& d : observability.held) std::cout << "held " << DescribeExtrinsicDirection(d) << "\n";
    // The translation (3) and the rotation about the path (the LiDAR's x
    // axis in this scene) at least.
    ASSERT_GE(observability.held.size(), 4u);
    EXPECT_LE(observability.held.size(), 5u);
    lidar_only.extrinsic_held_rows = observability.held_rows;
    SolveJointBundle(&lidar_only, options);
    const Vector6d moved = ExtrinsicOffset(lidar_only.lidar_from_rig, prior.lidar_from_rig);
    // Each held combination of e (in the prior's whitened units, where 1 is
    // one prior sigma) is where it was given.
    EXPECT_LT((observability.held_rows * moved).cwiseAbs().maxCoeff(), 1e-6) << moved.transpose();
    // What was refined came closer to the truth.
    const Vector6d before = ExtrinsicOffset(scene.start.lidar_from_rig, scene.truth.lidar_from_rig);
    const Vector6d after = ExtrinsicOffset(lidar_only.lidar_from_rig, scene.truth.lidar_from_rig);
    EXPECT_LT(after.head<3>().norm(), before.head<3>().norm());
    // The standard deviations of the held directions are nil, those refined not.
    EXPECT_LT(observability.sigma.tail<3>().maxCoeff(), 1e-4);

    options.use_joint = true;
    JointBundleProblem joint = scene.start;
    joint.extrinsic_prior = prior;
    observability = EstimateExtrinsicObservability(joint, options);
    DecideObservedDirections(prior.Information(), kRatio, &observability);
    for (const Vector6d& d : observability.held) std::cout << "held with joint " << DescribeExtrinsicDirection(d) << "\n";
    EXPECT_TRUE(observability.held.empty());
    joint.extrinsic_held_rows = observability.held_rows;
    SolveJointBundle(&joint, options);
    EXPECT_LT((joint.lidar_from_rig.translation - scene.truth.lidar_from_rig.translation).norm(),
              2e-3);
    EXPECT_LT(RotationErrorDeg(joint.lidar_from_rig.rotation, scene.truth.lidar_from_rig.rotation),
              0.05);
  }
}

// A user's prior: the tighter it is, the less the extrinsic moves from the
// given value (on a turning path that observes it in every direction).
TEST(ExtrinsicPrior, ATighterPriorMovesTheExtrinsicLess) {
  Scene scene = MakeScene(2, false, 8, 5, 2);
  JointBundleOptions options;
  options.max_num_iterations = 100;
  double previous = 1e9;
  for (const auto& [rotation_deg, translation_m] :
       std::vector<std::pair<double, double>>{{10, 1}, {0.1, 0.005}, {0.01, 0.0005}}) {
    JointBundleProblem problem = scene.start;
    ExtrinsicPrior prior;
    prior.lidar_from_rig = scene.start.lidar_from_rig;
    prior.sigma_rotation_deg = rotation_deg;
    prior.sigma_translation_m = translation_m;
    problem.extrinsic_prior = prior;
    SolveJointBundle(&problem, options);
    const double moved =
        ExtrinsicOffset(problem.lidar_from_rig, prior.lidar_from_rig).tail<3>().norm();
    std::cout << "prior " << rotation_deg << " deg, " << translation_m << " m: moved " << moved << " m\n";
    EXPECT_LT(moved, previous);
    previous = moved;
    if (rotation_deg == 10) {
      // Loose: the truth, 5 cm from the start.
      EXPECT_LT((problem.lidar_from_rig.translation - scene.truth.lidar_from_rig.translation).norm(),
                1e-3);
    }
  }
  EXPECT_LT(previous, 0.01);
}

}  // namespace
}  // namespace colmap_lidar

namespace colmap_lidar {
namespace {

// The scans' planes and key points all turned by 1 degree about the
// LiDAR's y axis, the images and the joint planes true: the LiDAR-LiDAR
// residuals then see a LiDAR tilted by 1 degree (a systematic error of
// that kind, as KITTI's beam elevations are), the joint ones the true one.
// Solved against the true calibration, the two kinds pull the extrinsic
// part of the way; the cross-check finds them disagreeing far beyond their
// noise along that tilt, the move smaller than the disagreement, and holds
// it there: the calibration comes back to within a hundredth of a degree.
// Without the systematic error nothing is held.
TEST(ExtrinsicCrossCheck, ALidarLidarErrorTheJointResidualsDoNotShareIsHeldAtTheCalibration) {
  const JointRefinementOptions refinement;
  // Beyond 3 sigmas of the kinds' difference along it (0.2 degree in this
  // small scene at the default sigmas).
  const double kTiltDeg = 1.0;
  const Eigen::Quaterniond tilt(Eigen::AngleAxisd(Rad(kTiltDeg), Eigen::Vector3d::UnitY()));
  for (uint32_t seed : {3u, 6u, 11u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    for (bool tilted : {true, false}) {
      SCOPED_TRACE(tilted ? "LiDAR-LiDAR residuals tilted" : "all residuals true");
      Scene scene = MakeScene(seed, false, 10, 0, 0);
      if (tilted) {
        for (LidarPlaneObservation& o : scene.start.lidar) {
          o.point_in_lidar_a = tilt * o.point_in_lidar_a;
          o.plane_center_in_lidar_b = tilt * o.plane_center_in_lidar_b;
          o.plane_normal_in_lidar_b = tilt * o.plane_normal_in_lidar_b;
        }
      }
      JointBundleOptions options;
      options.max_num_iterations = 100;
      ExtrinsicPrior prior;
      prior.lidar_from_rig = scene.truth.lidar_from_rig;
      JointBundleProblem problem = scene.start;
      problem.extrinsic_prior = prior;
      SolveJointBundle(&problem, options);
      const double pulled_deg =
          RotationErrorDeg(problem.lidar_from_rig.rotation, prior.lidar_from_rig.rotation);
      std::cout << "solved freely: extrinsic " << pulled_deg << " deg from the calibration\n";

      ExtrinsicObservability observability = EstimateExtrinsicObservability(problem, options);
      ASSERT_TRUE(observability.estimated);
      ASSERT_TRUE(observability.with_lidar_only && observability.with_joint_only);
      DecideObservedDirections(prior.Information(), refinement.min_extrinsic_information_ratio,
                               &observability);
      ASSERT_EQ(observability.observed_whitened.size(), 6u);
      const std::vector<ExtrinsicCrossCheck> checks = CrossCheckExtrinsic(
          observability, ExtrinsicOffset(problem.lidar_from_rig, prior.lidar_from_rig),
          refinement.extrinsic_cross_check_sigmas,
          refinement.min_extrinsic_change_over_disagreement);
      ASSERT_FALSE(checks.empty());
      std::vector<Vector6d> distrusted;
      for (const ExtrinsicCrossCheck& c : checks) {
        std::cout << (c.supported ? "supported " : "held ") << DescribeExtrinsicDirection(c.direction)
                  << ": change " << c.change << ", LiDAR-LiDAR alone " << c.with_lidar_only
                  << ", joint alone " << c.with_joint_only << ", sigma " << c.sigma << "\n";
        if (!c.supported) distrusted.push_back(c.direction_whitened);
      }
      if (!tilted) {
        EXPECT_TRUE(distrusted.empty());
        EXPECT_LT(pulled_deg, 0.005);
        continue;
      }
      // The kinds' estimates along the first direction tested (mostly the
      // tilt; the prior's whitening mixes in translation): the LiDAR-LiDAR
      // ones near the tilt, the joint ones near the truth (in prior sigmas,
      // 1 degree), the two together between.
      ASSERT_GE(distrusted.size(), 1u);
      EXPECT_GT(pulled_deg, 0.3) << "the tilt should pull the extrinsic when nothing is held";
      const ExtrinsicCrossCheck& first = checks.front();
      EXPECT_GT(std::abs(first.direction[1]), 0.8) << first.direction.transpose();
      EXPECT_NEAR(std::abs(first.with_lidar_only), kTiltDeg, 0.1);
      EXPECT_LT(std::abs(first.with_joint_only), 0.01);
      // Held there (put back to the calibration) and solved again, as the
      // refinement's rounds do, until the kinds agree in what is refined.
      double held_deg = pulled_deg;
      for (int round = 0; round < 3 && !distrusted.empty(); ++round) {
        DecideObservedDirections(prior.Information(), refinement.min_extrinsic_information_ratio,
                                 &observability, distrusted);
        problem.lidar_from_rig = prior.lidar_from_rig;
        problem.extrinsic_held_rows = observability.held_rows;
        SolveJointBundle(&problem, options);
        held_deg = RotationErrorDeg(problem.lidar_from_rig.rotation, prior.lidar_from_rig.rotation);
        std::cout << "held, round " << round + 1 << ": extrinsic " << held_deg
                  << " deg from the calibration\n";
        observability = EstimateExtrinsicObservability(problem, options);
        DecideObservedDirections(prior.Information(), refinement.min_extrinsic_information_ratio,
                                 &observability, distrusted);
        const size_t before = distrusted.size();
        for (const ExtrinsicCrossCheck& c : CrossCheckExtrinsic(
                 observability, ExtrinsicOffset(problem.lidar_from_rig, prior.lidar_from_rig),
                 refinement.extrinsic_cross_check_sigmas,
                 refinement.min_extrinsic_change_over_disagreement)) {
          if (!c.supported) distrusted.push_back(c.direction_whitened);
        }
        if (distrusted.size() == before) break;
      }
      EXPECT_LT(held_deg, 0.1);
      EXPECT_LT(held_deg, pulled_deg / 5);
    }
  }
}

}  // namespace
}  // namespace colmap_lidar

namespace colmap_lidar {
namespace {

// The scans of stations `from` on turned by `deg` about the LiDAR's y axis
// in their own frame (their key points and their planes), as if that part
// of the drive had the LiDAR mounted otherwise.
void TurnScansFrom(int from, double deg, JointBundleProblem* problem) {
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(Rad(deg), Eigen::Vector3d::UnitY()));
  for (LidarPlaneObservation& o : problem->lidar) {
    if (o.station_a >= from) o.point_in_lidar_a = turn * o.point_in_lidar_a;
    if (o.station_b >= from) {
      o.plane_center_in_lidar_b = turn * o.plane_center_in_lidar_b;
      o.plane_normal_in_lidar_b = turn * o.plane_normal_in_lidar_b;
    }
  }
  for (JointPlaneObservation& o : problem->joint) {
    if (o.station < from) continue;
    o.plane_center_in_lidar = turn * o.plane_center_in_lidar;
    o.plane_normal_in_lidar = turn * o.plane_normal_in_lidar;
  }
}

// A calibration 3 cm / 1 degree off: the adjustment corrects it, and each
// half of the scans alone puts the extrinsic where the whole does, within
// their sigmas. The calibration true but the second half's scans turned by
// 1 degree: the adjustment moves the extrinsic part of the way, the first
// half alone finds the calibration, the second the turn, and their
// chi-square is far beyond its number of directions. With every scan true
// and the calibration true nothing moves and the halves agree. (The
// observations are noise-free: what the halves show is the scans' error.)
TEST(ExtrinsicHalves, AChangeMadeByEveryScanShowsInBothHalvesOneMadeByHalfOfThemDoesNot) {
  const JointRefinementOptions refinement;
  for (uint32_t seed : {4u, 8u, 13u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    for (int scenario = 0; scenario < 3; ++scenario) {
      SCOPED_TRACE(scenario == 0   ? "calibration off"
                   : scenario == 1 ? "half the scans turned"
                                   : "all true");
      Scene scene = MakeScene(seed, false, 10, scenario == 0 ? 3 : 0, scenario == 0 ? 1 : 0);
      if (scenario == 1) TurnScansFrom(5, 1.0, &scene.start);
      JointBundleOptions options;
      options.max_num_iterations = 100;
      ExtrinsicPrior prior;
      prior.lidar_from_rig = scene.start.lidar_from_rig;  // the calibration: the start
      JointBundleProblem problem = scene.start;
      problem.extrinsic_prior = prior;
      SolveJointBundle(&problem, options);
      ExtrinsicObservability observability = EstimateExtrinsicObservability(problem, options);
      ASSERT_TRUE(observability.estimated);
      ASSERT_TRUE(observability.with_first_half && observability.with_second_half);
      EXPECT_EQ(observability.split_station, 5);
      DecideObservedDirections(prior.Information(), refinement.min_extrinsic_information_ratio,
                               &observability);
      const ExtrinsicHalvesComparison h = CompareExtrinsicHalves(
          observability, ExtrinsicOffset(problem.lidar_from_rig, prior.lidar_from_rig));
      ASSERT_TRUE(h.compared);
      std::cout << "change " << h.change << " (" << DescribeExtrinsicDirection(h.direction)
                << "): halves " << h.first << " (" << h.sigma_first << ") and " << h.second
                << " (" << h.sigma_second << "), chi-square " << h.chi_square << " over "
                << h.num_directions << "\n";
      EXPECT_EQ(h.num_directions, 6);
      if (scenario == 0) {
        // 3 cm and 1 degree: about 0.9 of the default prior's sigmas.
        EXPECT_GT(h.change, 0.7);
        EXPECT_NEAR(h.first, h.change, 3 * h.sigma_first + 0.02);
        EXPECT_NEAR(h.second, h.change, 3 * h.sigma_second + 0.02);
        EXPECT_LT(h.chi_square, 5.0 * h.num_directions);
      } else if (scenario == 1) {
        // Part of the way to the turn (1 degree, one prior sigma): 0.58-0.67.
        EXPECT_GT(h.change, 0.3);
        EXPECT_LT(h.change, 0.9);
        EXPECT_LT(std::abs(h.first), 3 * h.sigma_first);    // the calibration
        EXPECT_GT(h.second, 0.5);                           // the turn, most of it
        EXPECT_GT(h.chi_square, 10.0 * h.num_directions);  // 107-109 over 6
      } else {
        // Noise-free observations: nothing moves, the halves agree exactly.
        EXPECT_LT(h.change, 0.01);
        EXPECT_LT(h.chi_square, 1.0);
      }
    }
  }
}

}  // namespace
}  // namespace colmap_lidar

namespace colmap_lidar {
namespace {

// Two points 1e13 m ahead of the first two stations (as the triangulation
// once made of a distant point ahead of KITTI's car), each reprojecting
// exactly: their rays meet at nothing like a degree. They go with their
// observations, the room's points all stay, and the solve recovers the
// truth from an extrinsic 1 cm / 0.3 deg off.
// Kept (min_triangulation_angle_deg 0), they dominate Ceres's relative step
// size: the solve reads as converged after a step or two and stops some
// 10^5 times farther from the truth.
TEST(JointBundle, PointsWhoseRaysMeetAtTooSmallAnAngleGoAndNoLongerStopTheSolve) {
  for (const uint32_t seed : {3u, 8u}) {
    Scene scene = MakeScene(seed, false, 8, 1, 0.3);
    // Poses and points true: nothing but the new points is an outlier.
    scene.start.rig_from_world = scene.truth.rig_from_world;
    scene.start.points_in_world = scene.truth.points_in_world;
    const size_t num_room_points = scene.start.points_in_world.size();
    for (int k = 0; k < 2; ++k) {
      const Rigid3d world_from_rig = scene.truth.rig_from_world[static_cast<size_t>(k)].Inverse();
      const Eigen::Vector3d far =
          world_from_rig * Eigen::Vector3d(0.1 * (k + 1), -0.05, 1e13);
      for (JointBundleProblem* p : {&scene.truth, &scene.start}) {
        const size_t index = p->points_in_world.size();
        p->points_in_world.push_back(far);
        for (int s = 0; s < 2; ++s) {
          for (const bool right : {false, true}) {
            Rigid3d cam_from_world = scene.truth.rig_from_world[static_cast<size_t>(s)];
            if (right) cam_from_world = scene.truth.right_from_left * cam_from_world;
            const Eigen::Vector3d c = cam_from_world * far;
            p->camera.push_back({s, right, index, c.head<2>() / c.z(), 800});
          }
        }
      }
    }
    JointBundleOptions options;
    options.max_num_iterations = 100;
    for (const double min_angle_deg : {1.0, 0.0}) {
      JointBundleProblem problem = scene.start;
      options.min_triangulation_angle_deg = min_angle_deg;
      const OutlierCounts removed = RemoveJointBundleOutliers(&problem, options);
      SolveJointBundle(&problem, options);
      const double extrinsic_m = (problem.lidar_from_rig.translation -
                                  scene.truth.lidar_from_rig.translation).norm();
      if (min_angle_deg > 0) {
        EXPECT_EQ(removed.points, 2u) << "seed " << seed;
        EXPECT_EQ(removed.camera, 8u) << "seed " << seed;
        size_t room_points_seen = 0;
        std::vector<bool> seen(problem.points_in_world.size(), false);
        for (const BundleCameraObservation& o : problem.camera) seen[o.point] = true;
        for (size_t p = 0; p < num_room_points; ++p) room_points_seen += seen[p];
        EXPECT_EQ(room_points_seen, num_room_points) << "seed " << seed;
        EXPECT_LT(extrinsic_m, 1e-7) << "seed " << seed;
      } else {
        EXPECT_EQ(removed.points, 0u) << "seed " << seed;
        EXPECT_GT(extrinsic_m, 1e-5) << "seed " << seed;  // 21 and 44 micrometres
      }
      std::cout << "seed " << seed << " min angle " << min_angle_deg << ": extrinsic "
                << extrinsic_m * 1000 << " mm off\n";
    }
  }
}

}  // namespace
}  // namespace colmap_lidar
