// The associations of the joint refinement (sfm/joint_refinement.h) on
// scans of a box room sampled by hand: at the true poses every key point and
// every visual point meets the plane it lies on; a wrong pose loses them.
#include "sfm/joint_refinement.h"

#include <cmath>
#include <iostream>
#include <memory>
#include <optional>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

namespace colmap_lidar {
namespace {

// Points on the floor and the four walls of a 12 x 8 x 3 m room around the
// origin, 5 cm apart with 3 mm noise.
std::vector<Eigen::Vector3d> RoomPoints(std::mt19937& rng) {
  std::normal_distribution<double> noise(0, 0.003);
  std::vector<Eigen::Vector3d> points;
  for (double a = -6; a <= 6; a += 0.05) {
    for (double b = -4; b <= 4; b += 0.05) points.emplace_back(a, b, noise(rng));
  }
  for (double a = -6; a <= 6; a += 0.05) {
    for (double z = 0; z <= 3; z += 0.05) {
      points.emplace_back(a, 4 + noise(rng), z);
      points.emplace_back(a, -4 + noise(rng), z);
    }
  }
  for (double b = -4; b <= 4; b += 0.05) {
    for (double z = 0; z <= 3; z += 0.05) {
      points.emplace_back(6 + noise(rng), b, z);
      points.emplace_back(-6 + noise(rng), b, z);
    }
  }
  return points;
}

struct Room {
  JointBundleProblem problem;
  std::vector<std::vector<Eigen::Vector3d>> scan_points;  // in each LiDAR frame
  std::vector<ScanPlanes> scans;
  std::vector<const ScanPlanes*> planes;
};

// Three stations 1 m apart along x, each scan the room in its LiDAR frame;
// visual points on the walls and the floor, seen by every station's left
// camera.
Room MakeRoom() {
  std::mt19937 rng(3);
  const std::vector<Eigen::Vector3d> world = RoomPoints(rng);
  Room room;
  JointBundleProblem& p = room.problem;
  Eigen::Matrix3d lidar_from_cam;
  lidar_from_cam << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  p.lidar_from_rig = Rigid3d(Eigen::Quaterniond(lidar_from_cam), Eigen::Vector3d(0.1, 0.2, -0.3));
  p.right_from_left = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.4, 0, 0));
  Eigen::Matrix3d world_from_rig_rotation;  // looking along +y, y down
  world_from_rig_rotation << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  for (int s = 0; s < 3; ++s) {
    const Rigid3d world_from_rig(Eigen::Quaterniond(world_from_rig_rotation),
                                 Eigen::Vector3d(-1.0 + s, 0.3 * s, 1.5));
    p.rig_from_world.push_back(world_from_rig.Inverse());
  }
  p.fixed_station = 0;
  ScanPlanesOptions options;
  options.num_neighbours = 20;
  for (int s = 0; s < 3; ++s) {
    const Rigid3d lidar_from_world = p.lidar_from_rig * p.rig_from_world[static_cast<size_t>(s)];
    std::vector<Eigen::Vector3d> scan;
    for (const Eigen::Vector3d& x : world) scan.push_back(lidar_from_world * x);
    room.scans.emplace_back(scan, options);
    room.scan_points.push_back(std::move(scan));
  }
  for (const ScanPlanes& scan : room.scans) room.planes.push_back(&scan);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < 400; ++k) {
    // The wall the rig faces, the floor before it, the side walls: planes
    // of three directions, so that the joint residuals fix every direction
    // of the extrinsic.
    const Eigen::Vector3d x = k % 4 == 0   ? Eigen::Vector3d(3 * u(rng), 4, 1.5 + u(rng))
                              : k % 4 == 1 ? Eigen::Vector3d(2 * u(rng), 2.5 + u(rng), 0)
                              : k % 4 == 2 ? Eigen::Vector3d(6, 2.5 + u(rng), 1.5 + u(rng))
                                           : Eigen::Vector3d(-6, 2.5 + u(rng), 1.5 + u(rng));
    for (int s = 0; s < 3; ++s) {
      const Eigen::Vector3d in_cam = p.rig_from_world[static_cast<size_t>(s)] * x;
      p.camera.push_back({s, false, p.points_in_world.size(), in_cam.head<2>() / in_cam.z(), 800});
    }
    p.points_in_world.push_back(x);
  }
  return room;
}

TEST(JointRefinement, AtTheTruePosesEveryPointMeetsItsPlane) {
  Room room = MakeRoom();
  JointRefinementOptions options;
  options.num_threads = 2;
  const auto key_points = SampleScanKeyPoints(room.planes, options);
  ASSERT_EQ(key_points.size(), 3u);
  for (const auto& keys : key_points) {
    EXPECT_GT(keys.size(), 300u);
    EXPECT_LE(keys.size(), options.max_key_points_per_scan);
  }
  room.problem.lidar =
      AssociateLidarObservations(room.problem, {0, 1, 2}, room.planes, key_points, options);
  // Each scan's key points against both other scans: nearly all find a plane.
  size_t num_keys = 0;
  for (const auto& keys : key_points) num_keys += keys.size();
  EXPECT_GT(room.problem.lidar.size(), 2 * num_keys * 9 / 10);
  for (const LidarPlaneObservation& o : room.problem.lidar) EXPECT_NE(o.station_a, o.station_b);
  const ResidualStats lidar = ComputeJointBundleStats(room.problem).lidar;
  EXPECT_LT(lidar.rms, 0.004);  // the scans' 3 mm noise
  options.max_joint_stations_per_point = 0;  // all: every point in every scan
  room.problem.joint = AssociateJointObservations(room.problem, room.planes, options);
  EXPECT_EQ(room.problem.joint.size(), 3 * room.problem.points_in_world.size());
  // At most two per point, the nearest scans: the point's two nearest
  // stations of the three (by the truth).
  options.max_joint_stations_per_point = 2;
  const std::vector<JointPlaneObservation> nearest =
      AssociateJointObservations(room.problem, room.planes, options);
  EXPECT_EQ(nearest.size(), 2 * room.problem.points_in_world.size());
  for (const JointPlaneObservation& o : nearest) {
    const Eigen::Vector3d& x = room.problem.points_in_world[o.point];
    int nearer = 0;
    for (int s = 0; s < 3; ++s) {
      const Eigen::Vector3d sensor =
          (room.problem.lidar_from_rig * room.problem.rig_from_world[static_cast<size_t>(s)])
              .Inverse()
              .translation;
      const Eigen::Vector3d own =
          (room.problem.lidar_from_rig * room.problem.rig_from_world[static_cast<size_t>(o.station)])
              .Inverse()
              .translation;
      if ((sensor - x).norm() < (own - x).norm()) ++nearer;
    }
    EXPECT_LE(nearer, 1) << "point " << o.point << " station " << o.station;
  }
  const ResidualStats joint = ComputeJointBundleStats(room.problem).joint;
  EXPECT_LT(joint.rms, 0.003);
  // Station 1 raised by 0.5 m: the floor's key points, mapped into its scan,
  // float 0.5 m above the floor and meet no plane (the walls, vertical,
  // still match).
  JointBundleProblem raised = room.problem;
  raised.rig_from_world[1] =
      (raised.rig_from_world[1].Inverse() * Rigid3d(Eigen::Quaterniond::Identity(),
                                                      raised.rig_from_world[1].rotation *
                                                          Eigen::Vector3d(0, 0, 0.5)))
          .Inverse();
  ASSERT_NEAR((raised.rig_from_world[1].Inverse().translation -
               room.problem.rig_from_world[1].Inverse().translation).norm(), 0.5, 1e-9);
  auto into_1 = [](const std::vector<LidarPlaneObservation>& list) {
    size_t n = 0;
    for (const LidarPlaneObservation& o : list) n += o.station_b == 1 ? 1 : 0;
    return n;
  };
  const size_t true_into_1 = into_1(room.problem.lidar);
  const size_t raised_into_1 =
      into_1(AssociateLidarObservations(raised, {0, 1, 2}, room.planes, key_points, options));
  EXPECT_LT(raised_into_1, true_into_1 * 3 / 4);
  EXPECT_GT(raised_into_1, true_into_1 / 4);
  // Only the nearest stations within range: none within 0.5 m, none at all.
  options.max_station_distance = 0.5;
  EXPECT_TRUE(
      AssociateLidarObservations(room.problem, {0, 1, 2}, room.planes, key_points, options).empty());
  // A station without a scan takes part in neither kind.
  std::vector<const ScanPlanes*> without_1 = room.planes;
  without_1[1] = nullptr;
  options = JointRefinementOptions();
  for (const LidarPlaneObservation& o :
       AssociateLidarObservations(room.problem, {0, 1, 2}, without_1, key_points, options)) {
    EXPECT_NE(o.station_a, 1);
    EXPECT_NE(o.station_b, 1);
  }
  for (const JointPlaneObservation& o : AssociateJointObservations(room.problem, without_1, options)) {
    EXPECT_NE(o.station, 1);
  }
}

// From a pose 10 cm / 1 degree off and an extrinsic 5 cm / 2 degrees off,
// the rounds bring both back.
TEST(JointRefinement, RoundsRecoverAPerturbedPoseAndExtrinsic) {
  Room room = MakeRoom();
  const JointBundleProblem truth = room.problem;
  JointBundleProblem& p = room.problem;
  p.rig_from_world[2] =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 180, Eigen::Vector3d::UnitY())),
              Eigen::Vector3d(0.06, -0.05, 0.06)) *
      p.rig_from_world[2];
  p.lidar_from_rig =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(2 * M_PI / 180,
                                                   Eigen::Vector3d(1, 2, 3).normalized())),
              Eigen::Vector3d(0.03, -0.03, 0.03)) *
      p.lidar_from_rig;
  JointRefinementOptions options;
  options.num_threads = 2;
  options.max_association_distance = 0.3;
  const JointRefinementResult result = RefineJointly(&p, {0, 1, 2}, room.planes, options, nullptr);
  ASSERT_FALSE(result.rounds.empty());
  EXPECT_GT(result.initial.joint.rms, 0.02);
  EXPECT_LT(result.final.joint.rms, 0.004);
  const Rigid3d pose_error = p.rig_from_world[2] * truth.rig_from_world[2].Inverse();
  EXPECT_LT(pose_error.translation.norm(), 0.005);
  EXPECT_LT(pose_error.rotation.angularDistance(Eigen::Quaterniond::Identity()) * 180 / M_PI, 0.05);
  const Rigid3d extrinsic_error = p.lidar_from_rig * truth.lidar_from_rig.Inverse();
  EXPECT_LT((p.lidar_from_rig.translation - truth.lidar_from_rig.translation).norm(), 0.01);
  EXPECT_LT(extrinsic_error.rotation.angularDistance(Eigen::Quaterniond::Identity()) * 180 / M_PI,
            0.2);
}

// Planes built anew at each Acquire and freed at each Release, as the mapper
// does to keep them out of the solver's memory: the rounds must come out the
// same as with planes kept throughout, each round asking once and letting go
// before it solves.
class RebuiltScanPlanes : public ScanPlanesSource {
 public:
  explicit RebuiltScanPlanes(const Room& room) : room_(room) {}
  std::vector<const ScanPlanes*> Acquire() override {
    EXPECT_TRUE(built_.empty()) << "acquired twice without a release";
    ++num_acquired;
    for (const auto& points : room_.scan_points) {
      built_.push_back(std::make_unique<ScanPlanes>(points, room_.scans[0].options()));
    }
    std::vector<const ScanPlanes*> planes;
    for (const auto& p : built_) planes.push_back(p.get());
    return planes;
  }
  void Release() override {
    EXPECT_FALSE(built_.empty()) << "released without an acquire";
    ++num_released;
    built_.clear();
  }
  int num_acquired = 0, num_released = 0;

 private:
  const Room& room_;
  std::vector<std::unique_ptr<ScanPlanes>> built_;
};

TEST(JointRefinement, PlanesFreedBeforeEachSolveGiveTheSameRounds) {
  Room room = MakeRoom();
  JointBundleProblem& p = room.problem;
  p.rig_from_world[2] =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 180, Eigen::Vector3d::UnitZ())),
              Eigen::Vector3d(0.05, 0.04, -0.03)) *
      p.rig_from_world[2];
  JointBundleProblem rebuilt_problem = p;
  JointRefinementOptions options;
  options.num_threads = 1;  // the same sums in the same order: equal to the last bit
  options.max_association_distance = 0.3;
  const JointRefinementResult kept = RefineJointly(&p, {0, 1, 2}, room.planes, options, nullptr);
  RebuiltScanPlanes source(room);
  const JointRefinementResult rebuilt =
      RefineJointly(&rebuilt_problem, {0, 1, 2}, &source, options, nullptr);
  ASSERT_GE(kept.rounds.size(), 2u);
  ASSERT_EQ(rebuilt.rounds.size(), kept.rounds.size());
  EXPECT_EQ(source.num_acquired, static_cast<int>(kept.rounds.size()));
  EXPECT_EQ(source.num_released, source.num_acquired);
  for (size_t r = 0; r < kept.rounds.size(); ++r) {
    EXPECT_EQ(rebuilt.rounds[r].num_lidar, kept.rounds[r].num_lidar) << "round " << r;
    EXPECT_EQ(rebuilt.rounds[r].num_joint, kept.rounds[r].num_joint) << "round " << r;
    EXPECT_EQ(rebuilt.rounds[r].final_cost, kept.rounds[r].final_cost) << "round " << r;
  }
  for (int s = 0; s < 3; ++s) {
    EXPECT_EQ(rebuilt_problem.rig_from_world[s].translation, p.rig_from_world[s].translation);
  }
  EXPECT_EQ(rebuilt_problem.lidar_from_rig.translation, p.lidar_from_rig.translation);
}

}  // namespace
}  // namespace colmap_lidar

namespace colmap_lidar {
namespace {

// Each of the extrinsic's thresholds is checked, the message naming it.
// The room with a 1 x 1 m sign 6 cm in front of the wall y = 4 (x in
// [0, 1], z in [1, 2]; the wall behind it hidden), scanned from each
// station: a visual point on the sign's edge, whose patch straddles the
// step (within max_plane_rms, but rougher than the scans' own limit, which
// the room's edges put at about 1 cm), takes no joint observation; one on
// the open wall takes one in every scan. NearestPlane, which the LiDAR-LiDAR
// residuals use, still gives the edge's plane.
TEST(JointRefinement, JointObservationsTakeOnlyPlanesAsFlatAsTheScansOwn) {
  Room room = MakeRoom();
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0, 0.003);
  std::vector<Eigen::Vector3d> world;
  for (const Eigen::Vector3d& x : RoomPoints(rng)) {
    const bool behind_sign = std::abs(x.y() - 4) < 0.02 && x.x() >= -0.001 && x.x() <= 1.001 &&
                             x.z() >= 0.999 && x.z() <= 2.001;
    if (!behind_sign) world.push_back(x);
  }
  for (double a = 0; a <= 1.0001; a += 0.05) {
    for (double z = 1; z <= 2.0001; z += 0.05) world.emplace_back(a, 3.94 + noise(rng), z);
  }
  const Eigen::Vector3d on_edge(0.0, 3.97, 1.5), on_wall(-2.0, 4.0, 1.5);
  room.problem.points_in_world[0] = on_edge;
  room.problem.points_in_world[1] = on_wall;
  JointRefinementOptions options;
  options.max_joint_stations_per_point = 0;  // every scan
  for (const double quantile : {0.95, 1.0}) {
    SCOPED_TRACE(quantile);
    ScanPlanesOptions planes_options;
    planes_options.max_plane_rms_quantile = quantile;
    std::vector<ScanPlanes> scans;
    for (int s = 0; s < 3; ++s) {
      const Rigid3d lidar_from_world =
          room.problem.lidar_from_rig * room.problem.rig_from_world[static_cast<size_t>(s)];
      std::vector<Eigen::Vector3d> scan;
      for (const Eigen::Vector3d& x : world) scan.push_back(lidar_from_world * x);
      scans.emplace_back(scan, planes_options);
    }
    const std::vector<const ScanPlanes*> planes = {&scans[0], &scans[1], &scans[2]};
    int edge = 0, wall = 0;
    for (const JointPlaneObservation& o :
         AssociateJointObservations(room.problem, planes, options)) {
      edge += o.point == 0;
      wall += o.point == 1;
    }
    EXPECT_EQ(wall, 3);
    EXPECT_EQ(edge, quantile < 1 ? 0 : 3);
    for (int s = 0; s < 3; ++s) {
      const Rigid3d lidar_from_world =
          room.problem.lidar_from_rig * room.problem.rig_from_world[static_cast<size_t>(s)];
      const std::optional<PlanePatch> patch =
          scans[static_cast<size_t>(s)].NearestPlane(lidar_from_world * on_edge, 0.1);
      ASSERT_TRUE(patch.has_value()) << s;
      const double limit = scans[static_cast<size_t>(s)].plane_rms_limit();
      if (quantile < 1) {
        EXPECT_GT(patch->rms, limit) << s;
        EXPECT_GT(limit, planes_options.min_plane_rms_limit) << s;
      } else {
        EXPECT_EQ(limit, planes_options.max_plane_rms) << s;
      }
    }
  }
}

// The calibration test (min_extrinsic_fit_gain). With rig.json's extrinsic
// true and noisy images, the rounds move it by what the noise makes of a
// free extrinsic; solved again with the given value held, every kind of
// residual fits as well, so the given value comes back exactly. From an
// extrinsic 5 cm / 2 degrees off, the refined one fits far better and stays.
TEST(JointRefinement, ARefinedExtrinsicThatFitsNoBetterGivesWayToTheCalibration) {
  const Room room = MakeRoom();
  const Rigid3d truth = room.problem.lidar_from_rig;
  std::mt19937 rng(5);
  std::normal_distribution<double> pixel(0, 0.5);
  JointBundleProblem noisy = room.problem;
  for (BundleCameraObservation& o : noisy.camera) {
    o.xy += Eigen::Vector2d(pixel(rng), pixel(rng)) / o.focal_px;
  }
  JointRefinementOptions options;
  options.num_threads = 2;
  options.max_association_distance = 0.3;
  {
    SCOPED_TRACE("the calibration true");
    noisy.extrinsic_prior.emplace();
    noisy.extrinsic_prior->lidar_from_rig = truth;
    JointBundleProblem untested = noisy;
    JointRefinementOptions no_test = options;
    no_test.min_extrinsic_fit_gain = 0;
    const JointRefinementResult free =
        RefineJointly(&untested, {0, 1, 2}, room.planes, no_test, nullptr);
    EXPECT_FALSE(free.extrinsic_fit.tested);
    const Vector6d moved = ExtrinsicOffset(untested.lidar_from_rig, truth);
    std::cout << "untested, the extrinsic moved by " << 1000 * moved.tail<3>().norm() << " mm, "
              << moved.head<3>().norm() * 180 / M_PI << " deg\n";
    EXPECT_GT(moved.norm(), 0);
    JointBundleProblem tested = noisy;
    const JointRefinementResult result =
        RefineJointly(&tested, {0, 1, 2}, room.planes, options, nullptr);
    ASSERT_TRUE(result.extrinsic_fit.tested);
    std::cout << "calibration test: gain " << result.extrinsic_fit.gain << "\n";
    EXPECT_LT(result.extrinsic_fit.gain, options.min_extrinsic_fit_gain);
    EXPECT_FALSE(result.extrinsic_fit.refined_kept);
    EXPECT_EQ(ExtrinsicOffset(tested.lidar_from_rig, truth).norm(), 0);
    // The poses, solved with it, within 3 mm of the truth; the final
    // residuals are that solve's.
    for (int s = 1; s < 3; ++s) {
      const Rigid3d error = tested.rig_from_world[static_cast<size_t>(s)] *
                            room.problem.rig_from_world[static_cast<size_t>(s)].Inverse();
      EXPECT_LT(error.translation.norm(), 0.003) << s;
    }
    EXPECT_EQ(result.final.camera.median, result.extrinsic_fit.given.camera.median);
  }
  {
    SCOPED_TRACE("the calibration 5 cm / 2 degrees off");
    JointBundleProblem off = noisy;
    off.lidar_from_rig =
        Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(2 * M_PI / 180,
                                                     Eigen::Vector3d(1, 2, 3).normalized())),
                Eigen::Vector3d(0.03, -0.03, 0.03)) *
        truth;
    off.extrinsic_prior->lidar_from_rig = off.lidar_from_rig;
    const JointRefinementResult result =
        RefineJointly(&off, {0, 1, 2}, room.planes, options, nullptr);
    ASSERT_TRUE(result.extrinsic_fit.tested);
    std::cout << "calibration test: gain " << result.extrinsic_fit.gain << "\n";
    EXPECT_GT(result.extrinsic_fit.gain, 0.5);
    EXPECT_TRUE(result.extrinsic_fit.refined_kept);
    EXPECT_LT((off.lidar_from_rig.translation - truth.translation).norm(), 0.01);
    EXPECT_LT(RotationDistanceDeg(off.lidar_from_rig.rotation, truth.rotation), 0.2);
  }
}

TEST(JointRefinementOptions, TheExtrinsicsThresholdsAreChecked) {
  std::string error;
  EXPECT_TRUE(JointRefinementOptions().Check(&error)) << error;
  struct Bad {
    const char* name;
    void (*set)(JointRefinementOptions*);
  };
  const std::vector<Bad> bad = {
      {"min_extrinsic_information_ratio",
       [](JointRefinementOptions* o) { o->min_extrinsic_information_ratio = -1; }},
      {"min_extrinsic_information_ratio",
       [](JointRefinementOptions* o) { o->min_extrinsic_information_ratio = std::nan(""); }},
      {"max_extrinsic_change_sigmas",
       [](JointRefinementOptions* o) { o->max_extrinsic_change_sigmas = 0; }},
      {"extrinsic_cross_check_sigmas",
       [](JointRefinementOptions* o) { o->extrinsic_cross_check_sigmas = -0.5; }},
      {"max_hold_camera_rms_increase",
       [](JointRefinementOptions* o) { o->max_hold_camera_rms_increase = -0.01; }},
      {"max_solve_camera_median_increase",
       [](JointRefinementOptions* o) { o->max_solve_camera_median_increase = -0.01; }},
      {"max_solve_camera_median_increase",
       [](JointRefinementOptions* o) { o->max_solve_camera_median_increase = std::nan(""); }},
      {"min_extrinsic_change_over_disagreement",
       [](JointRefinementOptions* o) { o->min_extrinsic_change_over_disagreement = -1; }},
      {"min_extrinsic_fit_gain", [](JointRefinementOptions* o) { o->min_extrinsic_fit_gain = 1; }},
      {"min_extrinsic_fit_gain",
       [](JointRefinementOptions* o) { o->min_extrinsic_fit_gain = std::nan(""); }},
      {"min_extrinsic_fit_gain_to_release_holds",
       [](JointRefinementOptions* o) { o->min_extrinsic_fit_gain_to_release_holds = 1; }},
      {"min_extrinsic_fit_gain_to_release_holds",
       [](JointRefinementOptions* o) { o->min_extrinsic_fit_gain_to_release_holds = std::nan(""); }},
      {"min_extrinsic_step_m", [](JointRefinementOptions* o) { o->min_extrinsic_step_m = -1e-3; }},
      {"min_extrinsic_step_deg",
       [](JointRefinementOptions* o) { o->min_extrinsic_step_deg = std::nan(""); }},
  };
  for (const Bad& b : bad) {
    JointRefinementOptions options;
    b.set(&options);
    EXPECT_FALSE(options.Check(&error)) << b.name;
    EXPECT_NE(error.find(b.name), std::string::npos) << error;
  }
  // 0 turns the cross-check and the undoing of a solve off: allowed.
  JointRefinementOptions off;
  off.extrinsic_cross_check_sigmas = 0;
  off.max_solve_camera_median_increase = 0;
  off.min_extrinsic_fit_gain = 0;
  off.min_extrinsic_fit_gain_to_release_holds = 0;
  off.min_extrinsic_step_m = 0;
  off.min_extrinsic_step_deg = 0;
  EXPECT_TRUE(off.Check(&error)) << error;
}

}  // namespace
}  // namespace colmap_lidar
