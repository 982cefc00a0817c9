#include "sfm/lidar_backbone.h"

#include <cmath>
#include <random>
#include <regex>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "tests/scan_scenes.h"

namespace colmap_lidar {
namespace {

using test::Box;
using test::Pose;

// A street: the ground, one long facade along x (its face at y = 0, 8 m
// high) and, unless `lone_wall`, pillars and crates at irregular places in
// front of it, which fix the position along the facade.
std::vector<Box> Street(bool lone_wall) {
  std::vector<Box> solids = {
      {Eigen::Vector3d(-40, -30, -0.5), Eigen::Vector3d(50, 10, 0)},  // ground
      {Eigen::Vector3d(-40, 0, 0), Eigen::Vector3d(50, 1, 8)},        // facade
  };
  if (lone_wall) return solids;
  for (const double x : {-7.0, -1.5, 2.7, 6.9, 11.3, 16.0}) {
    solids.push_back({Eigen::Vector3d(x, -2.0, 0), Eigen::Vector3d(x + 0.6, -1.4, 3)});
  }
  solids.push_back({Eigen::Vector3d(0.5, -9, 0), Eigen::Vector3d(2.1, -7.8, 1.1)});
  solids.push_back({Eigen::Vector3d(8.0, -10, 0), Eigen::Vector3d(9.0, -8.5, 1.6)});
  return solids;
}

// The LiDAR in the rig (the left camera: x right, y down, z forward): turned
// to x forward, z up, 0.25 m above the camera, as building_loop.py mounts it.
Rigid3d LidarFromRig() {
  Eigen::Matrix3d lidar_axes_in_cam;
  lidar_axes_in_cam << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  const Rigid3d cam_from_lidar(Eigen::Quaterniond(lidar_axes_in_cam),
                               Eigen::Vector3d(0.2, -0.25, 0.05));
  return cam_from_lidar.Inverse();
}

// Stations 1.4 m apart along the street, 5 m in front of the facade, the
// LiDAR 1.6 m up; the rigs face the facade. `yaw_deg` turns each a little.
struct StreetStations {
  std::vector<Rigid3d> world_from_lidar;
  std::vector<std::vector<Eigen::Vector3d>> scans;
  std::vector<std::string> names;
};

StreetStations Stations(bool lone_wall, int num_stations, const std::vector<double>& yaw_deg) {
  StreetStations street;
  const std::vector<Box> solids = Street(lone_wall);
  for (int s = 0; s < num_stations; ++s) {
    const Rigid3d world_from_lidar =
        Pose(90 + yaw_deg[static_cast<size_t>(s)], 0, 0, Eigen::Vector3d(1.4 * s, -5, 1.6));
    street.world_from_lidar.push_back(world_from_lidar);
    street.scans.push_back(
        test::ScanOfSolids(solids, world_from_lidar, 32, 900, 25, 0.015, 100 + s));
    street.names.push_back("s" + std::to_string(s));
  }
  return street;
}

// Stations 1.4 m apart along x in a room with pillars and crates (from
// x = -2.8 m, within the room's free middle), the LiDAR 1.6 m up. Unlike
// the street's pillars, evenly 4-5 m apart, nothing in it repeats within
// the reach of the registrations' restarts (in the street one restart 1.5 m
// off ends 3.2 m away at the next pillars, and the backbone then rightly
// resolves nothing along them).
StreetStations RoomStations(int num_stations, const std::vector<double>& yaw_deg) {
  StreetStations room;
  const test::Scene scene = test::RandomRoom(7);
  for (int s = 0; s < num_stations; ++s) {
    const Rigid3d world_from_lidar = Pose(90 + yaw_deg[static_cast<size_t>(s)], 0, 0,
                                          Eigen::Vector3d(1.4 * s - 2.8, 0, 1.6));
    room.world_from_lidar.push_back(world_from_lidar);
    room.scans.push_back(test::ScanOf(scene, world_from_lidar, 32, 900, 25, 0.015, 100 + s));
    room.names.push_back("s" + std::to_string(s));
  }
  return room;
}

// The image motion of station j from i if the rigs were at world_from_lidar_i
// and world_from_lidar_j.
Rigid3d LeftJFromLeftI(const Rigid3d& world_from_lidar_i, const Rigid3d& world_from_lidar_j) {
  const Rigid3d lidar_from_rig = LidarFromRig();
  return lidar_from_rig.Inverse() * world_from_lidar_j.Inverse() * world_from_lidar_i *
         lidar_from_rig;
}

// An image motion's covariance: 2 cm and 0.2 degree in every direction.
Matrix6d ImageCovariance() {
  Vector6d sigma;
  const double rad = 0.2 * M_PI / 180;
  sigma << 0.02, 0.02, 0.02, rad, rad, rad;
  return sigma.array().square().matrix().asDiagonal();
}

TEST(LidarBackbone, TheChiSquareQuantileIsTheTabulatedOne) {
  EXPECT_NEAR(ChiSquareQuantileEvenDof(6, 0.999), 22.458, 1e-3);
  EXPECT_NEAR(ChiSquareQuantileEvenDof(2, 0.95), 5.991, 1e-3);
  EXPECT_NEAR(ChiSquareQuantileEvenDof(6, 0.5), 5.348, 1e-3);
  EXPECT_THROW(ChiSquareQuantileEvenDof(3, 0.5), std::invalid_argument);
}

TEST(LidarBackbone, APathOfRegisteredScansPredictsACorrectMotionAndRejectsAPanelSpacingShift) {
  const StreetStations street = RoomStations(5, {0, 3, -2, 4, -3});
  const LidarBackboneOptions options;
  const LidarBackbone backbone = BuildLidarBackbone(street.scans, street.names, {}, options, nullptr);
  ASSERT_EQ(backbone.edges.size(), 4u);  // the chain, one frame
  for (int s = 0; s < 5; ++s) EXPECT_EQ(backbone.frame[static_cast<size_t>(s)], 0);
  for (const BackboneEdge& edge : backbone.edges) EXPECT_FALSE(edge.ambiguous);

  // Stations 0 and 4 (5.6 m apart) through the chain's four steps.
  const BackbonePrediction prediction = PredictMotion(backbone, 0, 4);
  ASSERT_TRUE(prediction.has_path);
  EXPECT_EQ(prediction.path, (std::vector<int>{0, 1, 2, 3, 4}));
  const Rigid3d truth = street.world_from_lidar[4].Inverse() * street.world_from_lidar[0];
  const Rigid3d error = truth * prediction.lidar_j_from_lidar_i.Inverse();
  EXPECT_LT(error.translation.norm(), /*max_prediction_error_m=*/0.05);
  EXPECT_LT(RotationAngleDeg(error.rotation), /*max_prediction_error_deg=*/0.3);
  // Every direction resolved well below the 0.1 m / 2 degree bound.
  const Eigen::Matrix3d translation = prediction.covariance.topLeftCorner<3, 3>();
  EXPECT_LT(std::sqrt(translation.eigenvalues().real().maxCoeff()), 0.05);

  // The correct image motion is confirmed.
  const Rigid3d correct = LeftJFromLeftI(street.world_from_lidar[0], street.world_from_lidar[4]);
  const BackboneTest confirmed =
      TestMotionAgainstBackbone(prediction, correct, ImageCovariance(), LidarFromRig(), options);
  EXPECT_TRUE(confirmed.tested);
  EXPECT_TRUE(confirmed.confirms) << confirmed.mahalanobis_sq << " " << confirmed.unconstrained;
  EXPECT_FALSE(confirmed.contradicts);
  EXPECT_LE(confirmed.mahalanobis_sq, confirmed.bound);
  EXPECT_EQ(confirmed.unconstrained, "");

  // Station 4 placed one panel spacing (6.3 m) farther along the facade, as
  // identical panels fool the images into: many sigmas off.
  const Rigid3d shifted_world_from_lidar_4 =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(6.3, 0, 0)) *
      street.world_from_lidar[4];
  const BackboneTest shifted = TestMotionAgainstBackbone(
      prediction, LeftJFromLeftI(street.world_from_lidar[0], shifted_world_from_lidar_4),
      ImageCovariance(), LidarFromRig(), options);
  EXPECT_TRUE(shifted.contradicts);
  EXPECT_GT(shifted.mahalanobis_sq, 100 * shifted.bound);

  // And turned by 90 degrees, as at a building's corner.
  const Rigid3d turned_world_from_lidar_4 = street.world_from_lidar[4] * Pose(90, 0, 0, {0, 0, 0});
  const BackboneTest turned = TestMotionAgainstBackbone(
      prediction, LeftJFromLeftI(street.world_from_lidar[0], turned_world_from_lidar_4),
      ImageCovariance(), LidarFromRig(), options);
  EXPECT_TRUE(turned.contradicts);
  EXPECT_GT(turned.mahalanobis_sq, 100 * turned.bound);
}

TEST(LidarBackbone, ADirectRegistrationOfAFarPairJoinsTheBackboneWhenTheChainAgrees) {
  const StreetStations room = RoomStations(5, {0, 3, -2, 4, -3});
  const LidarBackbone backbone =
      BuildLidarBackbone(room.scans, room.names, {{0, 4}, {1, 2}}, LidarBackboneOptions(), nullptr);
  // (1, 2) is a chain step already; (0, 4) registers directly and agrees.
  ASSERT_EQ(backbone.edges.size(), 5u);
  EXPECT_FALSE(backbone.edges.back().chain);
  EXPECT_FALSE(backbone.edges.back().ambiguous);
  EXPECT_EQ(backbone.num_closures, 1u);
  EXPECT_EQ(backbone.num_direct_contradicted, 0u);
  EXPECT_GE(backbone.variance_factor, 1.0);
  const Rigid3d truth = room.world_from_lidar[4].Inverse() * room.world_from_lidar[0];
  const BackboneEdge& direct = backbone.edges.back();
  EXPECT_LT((truth * direct.lidar_j_from_lidar_i.Inverse()).translation.norm(), 0.05);
}

// In the street the pillars stand 4-5 m apart: the chain's first step, from
// the identity, has restarts stopping at the next pillars (1-2 m away) and
// is ambiguous. A far pair across it has no guess within the restarts'
// reach, so it is not registered: from anywhere GICP would stop at some
// pillars, sharply, and nothing would say which.
TEST(LidarBackbone, AFarPairAcrossAnAmbiguousStepIsNotRegistered) {
  const StreetStations street = Stations(false, 5, {0, 3, -2, 4, -3});
  const LidarBackbone backbone =
      BuildLidarBackbone(street.scans, street.names, {{0, 4}}, LidarBackboneOptions(), nullptr);
  ASSERT_EQ(backbone.edges.size(), 4u);
  EXPECT_TRUE(backbone.edges[0].ambiguous);
  EXPECT_EQ(backbone.num_direct_beyond_reach, 1u);
  EXPECT_EQ(backbone.num_closures, 0u);
}

TEST(LidarBackbone, AlongALoneWallTheShiftIsReportedUnconstrainedNotPassed) {
  const StreetStations street = Stations(true, 3, {0, 0, 0});
  const LidarBackboneOptions options;
  const LidarBackbone backbone = BuildLidarBackbone(street.scans, street.names, {}, options, nullptr);
  // Where the restarts stopped along the facade the Hessian knows nothing
  // of: not ambiguous, only unconstrained along it.
  for (const BackboneEdge& edge : backbone.edges) EXPECT_FALSE(edge.ambiguous);
  const BackbonePrediction prediction = PredictMotion(backbone, 0, 2);
  ASSERT_TRUE(prediction.has_path);
  // The facade and the ground fix everything but the shift along the facade.
  const Rigid3d shifted_world_from_lidar_2 =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(6.3, 0, 0)) *
      street.world_from_lidar[2];
  for (const Rigid3d& world_from_lidar_2 : {street.world_from_lidar[2], shifted_world_from_lidar_2}) {
    const BackboneTest test = TestMotionAgainstBackbone(
        prediction, LeftJFromLeftI(street.world_from_lidar[0], world_from_lidar_2),
        ImageCovariance(), LidarFromRig(), options);
    EXPECT_TRUE(test.tested);
    EXPECT_FALSE(test.contradicts) << test.mahalanobis_sq;
    EXPECT_FALSE(test.confirms);
    EXPECT_FALSE(test.Decides());
    // Along the facade: the world's x, which is the LiDAR's y at a heading
    // of 90 degrees.
    EXPECT_NE(test.unconstrained.find("translation along ("), std::string::npos)
        << test.unconstrained;
    const bool along_y = std::regex_search(
        test.unconstrained, std::regex(R"(translation along \(-?0\.00 -?1\.00 -?0\.00\))"));
    EXPECT_TRUE(along_y) << test.unconstrained;
    EXPECT_EQ(test.unconstrained.find("rotation"), std::string::npos) << test.unconstrained;
  }
}

TEST(LidarBackbone, ImageOdometryAlongALoneWallRejectsTheShiftTheScansAloneLeaveFree) {
  const StreetStations street = Stations(true, 4, {0, 0, 0, 0});
  const LidarBackboneOptions options;
  const LidarBackbone scans_only =
      BuildLidarBackbone(street.scans, street.names, {}, options, nullptr);
  ASSERT_EQ(scans_only.edges.size(), 3u);
  // The image motions of the neighbours, each 5 mm off along the facade, and
  // one of stations 1 and 2 turned by 90 degrees (contradicting the scans).
  auto motion = [&street](int i, int j, const Rigid3d& error) {
    return ImageMotion{i, j,
                       error * LeftJFromLeftI(street.world_from_lidar[static_cast<size_t>(i)],
                                              street.world_from_lidar[static_cast<size_t>(j)]),
                       ImageCovariance()};
  };
  const Rigid3d off(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.005, 0, 0));
  const std::vector<ImageMotion> motions = {motion(0, 1, off),
                                            motion(1, 2, Pose(90, 0, 0, {0, 0, 0})),
                                            motion(2, 3, off), motion(0, 3, Rigid3d())};
  LidarBackbone sharpened = scans_only;
  const std::vector<int> edge_of_motion =
      SharpenChainWithImageMotions(&sharpened, motions, LidarFromRig(), options);
  ASSERT_EQ(edge_of_motion.size(), 4u);
  EXPECT_GE(edge_of_motion[0], 0);
  EXPECT_EQ(edge_of_motion[1], -1);  // contradicts its step: left out
  EXPECT_GE(edge_of_motion[2], 0);
  EXPECT_EQ(edge_of_motion[3], -1);  // not a chain step
  EXPECT_EQ(sharpened.edges[static_cast<size_t>(edge_of_motion[0])].image_motion, 0);

  // Stations 0 and 3 through the chain (the middle step from the scans
  // alone: its shift along the facade still free) ...
  const Rigid3d shifted_world_from_lidar_3 =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(6.3, 0, 0)) *
      street.world_from_lidar[3];
  const Rigid3d shifted = LeftJFromLeftI(street.world_from_lidar[0], shifted_world_from_lidar_3);
  EXPECT_FALSE(TestMotionAgainstBackbone(PredictMotion(sharpened, 0, 3), shifted,
                                         ImageCovariance(), LidarFromRig(), options)
                   .Decides());
  // ... and with it sharpened too: the panel-spacing shift is many sigmas off
  // the neighbours' motions, the correct motion is confirmed.
  const std::vector<ImageMotion> good_neighbours = {motion(0, 1, off), motion(1, 2, off),
                                                    motion(2, 3, off)};
  sharpened = scans_only;
  SharpenChainWithImageMotions(&sharpened, good_neighbours, LidarFromRig(), options);
  const BackbonePrediction prediction = PredictMotion(sharpened, 0, 3);
  const BackboneTest wrong =
      TestMotionAgainstBackbone(prediction, shifted, ImageCovariance(), LidarFromRig(), options);
  EXPECT_TRUE(wrong.contradicts);
  EXPECT_GT(wrong.mahalanobis_sq, 100 * wrong.bound);
  const BackboneTest correct = TestMotionAgainstBackbone(
      prediction, LeftJFromLeftI(street.world_from_lidar[0], street.world_from_lidar[3]),
      ImageCovariance(), LidarFromRig(), options);
  EXPECT_TRUE(correct.confirms) << correct.mahalanobis_sq << " " << correct.unconstrained;
  // Each sharpened step is no less certain than either measurement.
  for (size_t e = 0; e < 3; ++e) {
    EXPECT_LE(sharpened.edges[e].covariance.trace(), scans_only.edges[e].covariance.trace());
  }
}

TEST(LidarBackbone, AWrongDirectEdgeTheScansAdmitLeavesOnceTheChainIsSharpened) {
  const StreetStations street = Stations(true, 4, {0, 0, 0, 0});
  const LidarBackboneOptions options;
  LidarBackbone scans_only = BuildLidarBackbone(street.scans, street.names, {}, options, nullptr);
  ASSERT_EQ(scans_only.edges.size(), 3u);
  // A direct registration of stations 0 and 3 that slid one panel spacing
  // (6.3 m) along the facade, claiming 1 cm: the scans' chain, free along
  // the facade, does not contradict it.
  const Rigid3d truth = street.world_from_lidar[3].Inverse() * street.world_from_lidar[0];
  BackboneEdge wrong;
  wrong.station_i = 0;
  wrong.station_j = 3;
  wrong.lidar_j_from_lidar_i =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 6.3, 0)) * truth;
  wrong.covariance = Matrix6d::Identity() * 1e-4;
  scans_only.edges.push_back(wrong);
  LidarBackbone unsharpened = scans_only;
  SharpenChainWithImageMotions(&unsharpened, {}, LidarFromRig(), options);
  EXPECT_EQ(unsharpened.edges.size(), 4u);
  EXPECT_EQ(unsharpened.num_direct_contradicted, scans_only.num_direct_contradicted);

  std::vector<ImageMotion> neighbours;
  for (int i = 0; i < 3; ++i) {
    neighbours.push_back({i, i + 1,
                          LeftJFromLeftI(street.world_from_lidar[static_cast<size_t>(i)],
                                         street.world_from_lidar[static_cast<size_t>(i + 1)]),
                          ImageCovariance()});
  }
  LidarBackbone sharpened = scans_only;
  SharpenChainWithImageMotions(&sharpened, neighbours, LidarFromRig(), options);
  ASSERT_EQ(sharpened.edges.size(), 3u);  // the wrong edge left
  EXPECT_EQ(sharpened.num_direct_contradicted, scans_only.num_direct_contradicted + 1);
  const BackboneTest correct = TestMotionAgainstBackbone(
      PredictMotion(sharpened, 0, 3),
      LeftJFromLeftI(street.world_from_lidar[0], street.world_from_lidar[3]), ImageCovariance(),
      LidarFromRig(), options);
  EXPECT_TRUE(correct.confirms) << correct.mahalanobis_sq << " " << correct.unconstrained;
}

// A straight chain of 41 steps of 1.4 m whose scans' steps err as their
// covariance says (1 cm, 0.05 degree), and the image motions of the same
// pairs erring `image_error_scale` times what theirs claims (2 cm, 0.2
// degree); the first `num_fooled` image motions slid one panel spacing
// (6.3 m). The extrinsic is the identity and known exactly.
struct ChainAndImageMotions {
  LidarBackbone backbone;
  std::vector<ImageMotion> motions;
};

ChainAndImageMotions StepsMeasuredTwice(double image_error_scale, int num_fooled) {
  ChainAndImageMotions out;
  std::mt19937 random(5);
  std::normal_distribution<double> normal;
  Vector6d step_sigma;
  const double step_rad = 0.05 * M_PI / 180;
  step_sigma << 0.01, 0.01, 0.01, step_rad, step_rad, step_rad;
  const Vector6d image_sigma = ImageCovariance().diagonal().cwiseSqrt();
  auto draw = [&](const Vector6d& sigma) {
    Vector6d error;
    for (int k = 0; k < 6; ++k) error(k) = sigma(k) * normal(random);
    return error;
  };
  const int num_steps = 41;
  out.backbone.frame.assign(num_steps + 1, 0);
  const Rigid3d truth(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-1.4, 0, 0));
  for (int s = 0; s < num_steps; ++s) {
    BackboneEdge step;
    step.station_i = s;
    step.station_j = s + 1;
    step.chain = true;
    step.lidar_j_from_lidar_i = Exp(draw(step_sigma)) * truth;
    step.covariance = step_sigma.array().square().matrix().asDiagonal();
    out.backbone.edges.push_back(step);
    Rigid3d image = Exp(draw(image_error_scale * image_sigma)) * truth;
    if (s < num_fooled) image = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(6.3, 0, 0)) * image;
    out.motions.push_back({s, s + 1, image, ImageCovariance()});
  }
  return out;
}

TEST(LidarBackbone, ImageMotionsErringTwiceTheirClaimedSigmaGetAVarianceFactorOfFour) {
  LidarBackboneOptions options;
  options.lidar_from_rig_covariance.setZero();
  const ChainAndImageMotions calibrated = StepsMeasuredTwice(1, 0);
  const double calibrated_factor =
      ImageMotionVarianceFactor(calibrated.backbone, calibrated.motions, Rigid3d(), options);
  EXPECT_GE(calibrated_factor, 1);
  EXPECT_LT(calibrated_factor, 1.3);
  // The median of 41 squared distances: about 12% of relative scatter.
  const ChainAndImageMotions optimistic = StepsMeasuredTwice(2, 0);
  const double factor =
      ImageMotionVarianceFactor(optimistic.backbone, optimistic.motions, Rigid3d(), options);
  EXPECT_NEAR(factor, 4, 1.2);
  // Eight image motions fooled by a repeat move the median, not the scale.
  const ChainAndImageMotions fooled = StepsMeasuredTwice(2, 8);
  const double fooled_factor =
      ImageMotionVarianceFactor(fooled.backbone, fooled.motions, Rigid3d(), options);
  EXPECT_NEAR(fooled_factor, 4, 1.6);
  // With the factor the correct steps' image motions sharpen their steps and
  // the fooled ones do not; without it some correct ones stay out.
  auto num_sharpened = [&](double image_variance_factor) {
    LidarBackbone sharpened = fooled.backbone;
    std::vector<ImageMotion> scaled = fooled.motions;
    for (ImageMotion& motion : scaled) motion.covariance *= image_variance_factor;
    const std::vector<int> edge =
        SharpenChainWithImageMotions(&sharpened, scaled, Rigid3d(), options);
    int correct = 0, wrong = 0;
    for (size_t m = 0; m < edge.size(); ++m) (m < 8 ? wrong : correct) += edge[m] >= 0 ? 1 : 0;
    return std::make_pair(correct, wrong);
  };
  EXPECT_EQ(num_sharpened(fooled_factor), std::make_pair(33, 0));
  EXPECT_LT(num_sharpened(1).first, 33);
}

TEST(LidarBackbone, AMotionThatSharpenedItsStepIsNotJudgedByADirectEdgeTheSharpenedChainLeftOut) {
  // Three stations 1.4 m apart along x. The scans fix the step 1-2 but not
  // the step 0-1 along x (10 m); a wrong direct registration 0-2, one panel
  // spacing (6.3 m) off along x and claiming 1 cm, is the path of least
  // variance from 0 to 1 until the image motions sharpen the chain.
  auto edge = [](int i, int j, double x, double sigma_x, bool chain) {
    BackboneEdge e;
    e.station_i = i;
    e.station_j = j;
    e.chain = chain;
    e.lidar_j_from_lidar_i = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(x, 0, 0));
    Vector6d variance;
    variance << sigma_x * sigma_x, 1e-4, 1e-4, 1e-8, 1e-8, 1e-8;
    e.covariance = variance.asDiagonal();
    return e;
  };
  LidarBackbone scans_only;
  scans_only.frame.assign(3, 0);
  scans_only.edges = {edge(0, 1, -1.4, 10, true), edge(1, 2, -1.4, 0.01, true),
                      edge(0, 2, -2.8 + 6.3, 0.01, false)};
  LidarBackboneOptions options;
  options.lidar_from_rig_covariance.setZero();
  const Rigid3d step(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-1.4, 0, 0));
  const std::vector<ImageMotion> motions = {{0, 1, step, ImageCovariance()},
                                            {1, 2, step, ImageCovariance()}};
  LidarBackbone sharpened = scans_only;
  const std::vector<int> own_step =
      SharpenChainWithImageMotions(&sharpened, motions, Rigid3d(), options);
  ASSERT_EQ(own_step, (std::vector<int>{0, 1}));
  ASSERT_EQ(sharpened.edges.size(), 2u);  // the wrong direct edge left
  // Judged by the scans-only backbone, the correct motion 0-1 would go
  // through the wrong edge and be rejected.
  const BackboneTest through_wrong_edge = TestMotionAgainstBackbone(
      PredictMotion(scans_only, 0, 1), step, ImageCovariance(), Rigid3d(), options);
  EXPECT_TRUE(through_wrong_edge.contradicts) << through_wrong_edge.mahalanobis_sq;
  // Its own step as the scans measured it, the rest sharpened: not
  // contradicted, and the shift along x the scans leave free is said.
  const BackbonePrediction prediction = PredictImageMotion(sharpened, scans_only, own_step[0], 0, 1);
  EXPECT_EQ(prediction.path, (std::vector<int>{0, 1}));
  const BackboneTest test =
      TestMotionAgainstBackbone(prediction, step, ImageCovariance(), Rigid3d(), options);
  EXPECT_FALSE(test.contradicts) << test.mahalanobis_sq;
  EXPECT_FALSE(test.confirms);
  EXPECT_NE(test.unconstrained.find("translation along (1.00 0.00 0.00)"), std::string::npos)
      << test.unconstrained;
  EXPECT_THROW(PredictImageMotion(sharpened, scans_only, 5, 0, 1), std::invalid_argument);
}

TEST(LidarBackbone, AMotionKnownOnlyToMetresIsNotConfirmedByAPredictionOfCentimetres) {
  // Two stations whose scans fix their motion to a centimetre and a tenth
  // of a degree.
  LidarBackbone backbone;
  backbone.frame.assign(2, 0);
  BackboneEdge step;
  step.station_i = 0;
  step.station_j = 1;
  step.chain = true;
  step.lidar_j_from_lidar_i = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-8, 0, 0));
  Vector6d variance;
  const double rad = 0.1 * M_PI / 180;
  variance << 1e-4, 1e-4, 1e-4, rad * rad, rad * rad, rad * rad;
  step.covariance = variance.asDiagonal();
  backbone.edges.push_back(step);
  LidarBackboneOptions options;
  options.lidar_from_rig_covariance.setZero();
  const BackbonePrediction prediction = PredictMotion(backbone, 0, 1);
  // An image motion 11 m off that claims 5 m: within the bound, and the test
  // cannot tell it from the truth.
  const Rigid3d wrong(Eigen::Quaterniond::Identity(), Eigen::Vector3d(3, 0, 0));
  const Matrix6d loose = 625 * ImageCovariance();  // 0.5 m, 5 degrees
  const BackboneTest far_off = TestMotionAgainstBackbone(prediction, wrong, 100 * loose, Rigid3d(), options);
  EXPECT_FALSE(far_off.contradicts) << far_off.mahalanobis_sq;
  EXPECT_FALSE(far_off.confirms);
  EXPECT_NE(far_off.unconstrained.find("translation along"), std::string::npos)
      << far_off.unconstrained;
  // The truth, measured as loosely, is not confirmed either; measured to 2 cm
  // and 0.2 degree it is.
  EXPECT_FALSE(
      TestMotionAgainstBackbone(prediction, step.lidar_j_from_lidar_i, loose, Rigid3d(), options)
          .confirms);
  const BackboneTest tight = TestMotionAgainstBackbone(prediction, step.lidar_j_from_lidar_i,
                                                       ImageCovariance(), Rigid3d(), options);
  EXPECT_TRUE(tight.confirms) << tight.mahalanobis_sq << " " << tight.unconstrained;
}

// Two stations of a room 60 degrees and 4 m apart: beyond GICP's reach from
// the chain's first guess (the identity), so the step stops at one of
// several optima (walls matched to the wrong walls) and its restarts at
// others. The step is ambiguous: it places station 1, knows nothing along
// the offsets to those other optima, and does not reject the true motion.
TEST(LidarBackbone, AStepBeyondTheRegistrationsReachIsAmbiguousAndDoesNotRejectTheTruth) {
  const test::Scene scene = test::RandomRoom(5);
  const Rigid3d world_from_lidar_0 = Pose(20, 0, 0, Eigen::Vector3d(0, 0, 1.6));
  const Rigid3d world_from_lidar_1 = world_from_lidar_0 * Pose(60, 0, 0, {3, -2.6, 0});
  const std::vector<std::vector<Eigen::Vector3d>> scans = {
      test::ScanOf(scene, world_from_lidar_0, 32, 900, 25, 0.015, 5),
      test::ScanOf(scene, world_from_lidar_1, 32, 900, 25, 0.015, 1005)};
  const LidarBackboneOptions options;
  const LidarBackbone backbone = BuildLidarBackbone(scans, {"s0", "s1"}, {}, options, nullptr);
  ASSERT_EQ(backbone.edges.size(), 1u);
  EXPECT_TRUE(backbone.edges[0].ambiguous);
  EXPECT_EQ(backbone.frame[1], 0);
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eigen(backbone.edges[0].covariance);
  EXPECT_GE(eigen.eigenvalues().maxCoeff(), kUnconstrainedVariance);
  const BackbonePrediction prediction = PredictMotion(backbone, 0, 1);
  ASSERT_TRUE(prediction.has_path);
  const BackboneTest test =
      TestMotionAgainstBackbone(prediction, LeftJFromLeftI(world_from_lidar_0, world_from_lidar_1),
                                ImageCovariance(), LidarFromRig(), options);
  EXPECT_TRUE(test.tested);
  EXPECT_FALSE(test.contradicts) << test.mahalanobis_sq;
  EXPECT_FALSE(test.confirms);
  EXPECT_NE(test.unconstrained, "");
}

TEST(LidarBackbone, StationsWithoutAUsableScanAreInNoFrameAndPredictNothing) {
  StreetStations street = Stations(false, 3, {0, 0, 0});
  street.scans[1].clear();
  const LidarBackbone backbone =
      BuildLidarBackbone(street.scans, street.names, {}, LidarBackboneOptions(), nullptr);
  EXPECT_EQ(backbone.frame[1], -1);
  EXPECT_EQ(backbone.frame[0], 0);
  EXPECT_EQ(backbone.frame[2], 0);  // station 2 registers onto station 0
  EXPECT_FALSE(PredictMotion(backbone, 0, 1).has_path);
  EXPECT_TRUE(PredictMotion(backbone, 0, 2).has_path);
  ASSERT_EQ(backbone.warnings.size(), 1u);
  EXPECT_EQ(backbone.warnings[0], "station s1: no usable scan");
  const BackboneTest test = TestMotionAgainstBackbone(PredictMotion(backbone, 0, 1), Rigid3d(),
                                                      ImageCovariance(), LidarFromRig(),
                                                      LidarBackboneOptions());
  EXPECT_FALSE(test.tested);
  EXPECT_FALSE(test.Decides());
}

}  // namespace
}  // namespace colmap_lidar
