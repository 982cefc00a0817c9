#include "lidar/scan_planes.h"

#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

namespace colmap_lidar {
namespace {

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  // atan2 of |a x b| and a.b stays accurate for small angles, unlike acos.
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180 / M_PI;
}

// Points origin + i step u + j step v (i < nu, j < nv; u, v orthonormal),
// each moved along u x v by Gaussian noise of `noise` metres.
std::vector<Eigen::Vector3d> GridOnPlane(const Eigen::Vector3d& origin, const Eigen::Vector3d& u,
                                         const Eigen::Vector3d& v, int nu, int nv, double step,
                                         double noise, std::mt19937* rng) {
  const Eigen::Vector3d n = u.cross(v);
  std::normal_distribution<double> gauss(0, noise > 0 ? noise : 1);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      const double offset = noise > 0 ? gauss(*rng) : 0;
      points.push_back(origin + i * step * u + j * step * v + offset * n);
    }
  }
  return points;
}

// The wall x = 5, |y|, |z| <= 1, on a 2 cm grid.
std::vector<Eigen::Vector3d> Wall(double noise, std::mt19937* rng) {
  return GridOnPlane(Eigen::Vector3d(5, -1, -1), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(),
                     101, 101, 0.02, noise, rng);
}

// PCA's normal tilts by about noise / sqrt(sum of squared in-plane offsets)
// per axis: with 5 mm noise on a 2 cm grid that is ~6 degrees for 10
// neighbours and ~0.17 degrees for 300 (a disc of ~0.2 m), so the 1-degree
// checks use 300 and are six sigmas clear whatever the standard library's
// normal_distribution draws.
ScanPlanesOptions WideOptions() {
  ScanPlanesOptions options;
  options.num_neighbours = 300;
  return options;
}

TEST(ScanPlanes, PlaneOfAWallIsItsNormalAndCentre) {
  std::mt19937 rng(7);
  const ScanPlanes planes(Wall(/*noise=*/0.005, &rng), WideOptions());
  EXPECT_EQ(planes.NumPoints(), 101u * 101u);
  const Eigen::Vector3d query(4.95, 0.3, 0.2);  // 5 cm in front of the wall
  const std::optional<PlanePatch> patch = planes.NearestPlane(query, /*max_distance=*/0.1);
  ASSERT_TRUE(patch.has_value());
  EXPECT_EQ(patch->num_points, 300);
  // Towards the sensor at the origin, which is in front of the wall.
  EXPECT_LT(AngleDeg(patch->normal, Eigen::Vector3d(-1, 0, 0)), /*max_error_deg=*/1.0);
  EXPECT_NEAR(patch->normal.norm(), 1.0, 1e-12);
  EXPECT_NEAR(patch->normal.dot(query - patch->center), /*true distance=*/0.05, 0.01);
  // The mean of 300 offsets of 5 mm: 0.3 mm; the patch is a disc around the
  // foot of the query.
  EXPECT_NEAR(patch->center.x(), 5.0, 0.002);
  EXPECT_NEAR(patch->center.y(), 0.3, 0.02);
  EXPECT_NEAR(patch->center.z(), 0.2, 0.02);
  // 5 mm noise, less the 3 degrees of freedom of the fit: 4.97 mm.
  EXPECT_GE(patch->rms, 0.003);
  EXPECT_LE(patch->rms, 0.008);
}

// Thinned to 5 cm voxels, a wall sampled every 2 cm keeps one point per
// voxel it crosses (about one in six), and its plane is the same.
TEST(ScanPlanes, ThinnedIndexKeepsOnePointPerVoxelAndTheSamePlane) {
  std::mt19937 rng(11);
  // x = 5.025 +- 2 mm noise: inside one layer of voxels, 5.00 to 5.05.
  const std::vector<Eigen::Vector3d> wall =
      GridOnPlane(Eigen::Vector3d(5.025, -0.99, -0.99), Eigen::Vector3d::UnitY(),
                  Eigen::Vector3d::UnitZ(), 100, 100, 0.02, /*noise=*/0.002, &rng);
  ScanPlanesOptions options;
  options.index_voxel_size = 0.05;
  const ScanPlanes planes(wall, options);
  // y and z from -0.99 to 0.99 cross the 40 voxels from -1.00 to 1.00.
  EXPECT_EQ(planes.NumPoints(), 40u * 40u);
  const Eigen::Vector3d query(4.925, 0.31, -0.22);
  const std::optional<PlanePatch> patch = planes.NearestPlane(query, /*max_distance=*/0.2);
  ASSERT_TRUE(patch.has_value());
  EXPECT_LT(AngleDeg(patch->normal, Eigen::Vector3d(-1, 0, 0)), 1.0);
  EXPECT_NEAR(patch->normal.dot(query - patch->center), 0.1, 0.005);
  options.index_voxel_size = 0.6;  // not below max_patch_radius
  EXPECT_THROW(ScanPlanes(wall, options), std::invalid_argument);
}

TEST(ScanPlanes, NoiselessWallWithDefaultOptionsIsExact) {
  const ScanPlanes planes(Wall(/*noise=*/0, nullptr), ScanPlanesOptions());
  const std::optional<PlanePatch> patch =
      planes.NearestPlane(Eigen::Vector3d(5.2, -0.31, 0.47), /*max_distance=*/0.3);
  ASSERT_TRUE(patch.has_value());
  EXPECT_EQ(patch->num_points, 20);  // the declared default
  EXPECT_LT(AngleDeg(patch->normal, Eigen::Vector3d(-1, 0, 0)), 1e-6);
  EXPECT_NEAR(patch->center.x(), 5.0, 1e-12);
  EXPECT_LT(patch->rms, 1e-9);
  // Behind the wall the normal still faces the sensor: the distance is negative.
  EXPECT_NEAR(patch->normal.dot(Eigen::Vector3d(5.2, -0.31, 0.47) - patch->center), -0.2, 1e-9);
}

TEST(ScanPlanes, TiltedPlanesOfRandomOrientationGiveTheirNormal) {
  for (const unsigned seed : {1u, 2u, 3u, 4u, 5u, 6u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    std::mt19937 rng(seed);
    std::normal_distribution<double> gauss(0, 1);
    auto random_direction = [&] {
      return Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
    };
    // A plane through a point 4 m away, at least 1 m from the sensor (not
    // seen edge-on, so which side faces the sensor is clear).
    Eigen::Vector3d normal, through;
    do {
      normal = random_direction();
      through = 4 * random_direction();
    } while (std::abs(normal.dot(through)) < 1);
    const Eigen::Vector3d u = normal.unitOrthogonal();
    const Eigen::Vector3d v = normal.cross(u);
    const std::vector<Eigen::Vector3d> points =
        GridOnPlane(through - 1.0 * u - 1.0 * v, u, v, 101, 101, 0.02, /*noise=*/0.005, &rng);
    const ScanPlanes planes(points, WideOptions());
    const Eigen::Vector3d towards_sensor = normal.dot(through) > 0 ? -normal : normal;
    const Eigen::Vector3d query = through + 0.03 * towards_sensor + 0.2 * u - 0.1 * v;
    const std::optional<PlanePatch> patch = planes.NearestPlane(query, /*max_distance=*/0.1);
    ASSERT_TRUE(patch.has_value());
    EXPECT_LT(AngleDeg(patch->normal, towards_sensor), /*max_error_deg=*/1.0);
    EXPECT_GE(patch->normal.dot(-patch->center), 0);
    EXPECT_NEAR(patch->normal.dot(query - patch->center), 0.03, 0.01);
  }
}

TEST(ScanPlanes, QueryFartherThanMaxDistanceHasNoPlane) {
  ScanPlanesOptions options;
  options.max_patch_radius = 2;  // so that only max_distance decides
  const ScanPlanes planes(Wall(/*noise=*/0, nullptr), options);
  // The nearest wall point is 1 m away.
  const Eigen::Vector3d far(4, 0.1, 0.1);
  EXPECT_FALSE(planes.NearestPlane(far, /*max_distance=*/0.9).has_value());
  EXPECT_TRUE(planes.NearestPlane(far, /*max_distance=*/1.1).has_value());
  // 5 cm in front of a grid point.
  const Eigen::Vector3d near(4.95, 0.1, 0.1);
  EXPECT_FALSE(planes.NearestPlane(near, /*max_distance=*/0.04).has_value());
  EXPECT_TRUE(planes.NearestPlane(near, /*max_distance=*/0.06).has_value());
  EXPECT_FALSE(planes.NearestPlane(near, /*max_distance=*/-1).has_value());
  // Nowhere near the scan, and not a point at all.
  EXPECT_FALSE(planes.NearestPlane(Eigen::Vector3d(1e30, 0, 0), 1e31).has_value());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(planes.NearestPlane(Eigen::Vector3d(nan, 0, 0), 1).has_value());
}

// Two noiseless perpendicular walls, x = 5 (y <= 5) and y = 5 (x < 5),
// meeting in the vertical edge x = y = 5.
std::vector<Eigen::Vector3d> Corner() {
  std::vector<Eigen::Vector3d> points =
      GridOnPlane(Eigen::Vector3d(5, 3, -1), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(),
                  101, 101, 0.02, 0, nullptr);  // y in [3, 5]
  const std::vector<Eigen::Vector3d> other =
      GridOnPlane(Eigen::Vector3d(3, 5, -1), Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ(),
                  100, 101, 0.02, 0, nullptr);  // x in [3, 4.98]
  points.insert(points.end(), other.begin(), other.end());
  return points;
}

TEST(ScanPlanes, CornerOfTwoWallsIsTooRoughForAPlane) {
  const Eigen::Vector3d on_edge(5, 5, 0.01);
  ScanPlanesOptions loose;
  loose.max_plane_rms = 1;
  // The best plane through the 10 points around the edge cuts it at about
  // 45 degrees and misses them by millimetres.
  const std::optional<PlanePatch> rough = ScanPlanes(Corner(), loose).NearestPlane(on_edge, 0.1);
  ASSERT_TRUE(rough.has_value());
  EXPECT_GT(rough->rms, 0.004);
  EXPECT_LT(rough->rms, 0.02);

  ScanPlanesOptions strict;
  strict.max_plane_rms = 0.002;
  const ScanPlanes planes(Corner(), strict);
  EXPECT_FALSE(planes.NearestPlane(on_edge, 0.1).has_value());
  // Away from the edge each wall is a plane with its own normal.
  const std::optional<PlanePatch> wall_x = planes.NearestPlane(Eigen::Vector3d(4.97, 4, 0), 0.1);
  ASSERT_TRUE(wall_x.has_value());
  EXPECT_LT(AngleDeg(wall_x->normal, Eigen::Vector3d(-1, 0, 0)), 1e-6);
  const std::optional<PlanePatch> wall_y = planes.NearestPlane(Eigen::Vector3d(4, 4.97, 0), 0.1);
  ASSERT_TRUE(wall_y.has_value());
  EXPECT_LT(AngleDeg(wall_y->normal, Eigen::Vector3d(0, -1, 0)), 1e-6);
}

// The wall x = 5 (|y|, |z| <= 1, 5 mm noise) with a 0.4 m square sign 3 cm
// in front of it (y in [0, 0.4], z in [0.3, 0.7]); the wall behind the sign
// is hidden from the sensor at the origin.
std::vector<Eigen::Vector3d> WallWithSign(uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<Eigen::Vector3d> points;
  for (const Eigen::Vector3d& p : Wall(0.005, &rng)) {
    const bool behind_sign = p.y() >= 0 && p.y() <= 0.4 && p.z() >= 0.3 && p.z() <= 0.7;
    if (!behind_sign) points.push_back(p);
  }
  const std::vector<Eigen::Vector3d> sign =
      GridOnPlane(Eigen::Vector3d(4.97, 0, 0.3), Eigen::Vector3d::UnitY(),
                  Eigen::Vector3d::UnitZ(), 21, 21, 0.02, 0.005, &rng);
  points.insert(points.end(), sign.begin(), sign.end());
  return points;
}

TEST(ScanPlanes, APatchAcrossAStepIsRougherThanTheScansOwnLimit) {
  for (const uint32_t seed : {1u, 2u, 3u}) {
    SCOPED_TRACE(seed);
    const ScanPlanes planes(WallWithSign(seed), ScanPlanesOptions());  // 20 neighbours
    // 5 mm of noise: patches of 20 points have an rms of about 4.6 mm, and
    // the default quantile (with the few that straddle the sign's edge) is a
    // little above.
    EXPECT_GT(planes.plane_rms_limit(), 0.005);
    EXPECT_LT(planes.plane_rms_limit(), 0.008);

    // On the sign's edge half the patch is on the sign and half on the wall:
    // a plane tilted by degrees and rougher than the scan's own limit, but
    // within max_plane_rms, which alone NearestPlane applies.
    const std::optional<PlanePatch> tilted =
        planes.NearestPlane(Eigen::Vector3d(4.985, 0.0, 0.5), 0.1);
    ASSERT_TRUE(tilted.has_value());
    EXPECT_GT(tilted->rms, planes.plane_rms_limit());
    EXPECT_GT(AngleDeg(tilted->normal, Eigen::Vector3d(-1, 0, 0)), 5.0);

    // Off the edge, the wall and the sign are planes with the wall's normal,
    // within the limit.
    for (const Eigen::Vector3d& query :
         {Eigen::Vector3d(4.99, -0.5, -0.5), Eigen::Vector3d(4.96, 0.2, 0.5)}) {
      const std::optional<PlanePatch> flat = planes.NearestPlane(query, 0.1);
      ASSERT_TRUE(flat.has_value()) << query.transpose();
      EXPECT_LT(AngleDeg(flat->normal, Eigen::Vector3d(-1, 0, 0)), 10.0);
      EXPECT_LT(flat->rms, planes.plane_rms_limit());
    }
  }
}

TEST(ScanPlanes, TheScansOwnLimitStaysWithinItsBounds) {
  std::mt19937 rng(5);
  // A noiseless wall: every patch fits exactly; the limit is the floor.
  ScanPlanesOptions options;
  EXPECT_EQ(ScanPlanes(Wall(0, &rng), options).plane_rms_limit(), options.min_plane_rms_limit);
  // 10 cm of noise: every patch is rougher than max_plane_rms, which bounds
  // the limit (and then refuses them all).
  const ScanPlanes noisy(Wall(0.1, &rng), options);
  EXPECT_EQ(noisy.plane_rms_limit(), options.max_plane_rms);
  EXPECT_FALSE(noisy.NearestPlane(Eigen::Vector3d(4.99, 0, 0), 0.1).has_value());
  // A bound below the floor wins.
  options.max_plane_rms = 0.001;
  EXPECT_EQ(ScanPlanes(Wall(0, &rng), options).plane_rms_limit(), 0.001);
  // Quantile 1: max_plane_rms alone.
  options.max_plane_rms = 0.03;
  options.max_plane_rms_quantile = 1;
  EXPECT_EQ(ScanPlanes(Wall(0.005, &rng), options).plane_rms_limit(), 0.03);
  // Fewer points than samples, and points with no plane at all.
  options.max_plane_rms_quantile = 0.95;
  std::vector<Eigen::Vector3d> few;  // 3 x 11 points of the noisy wall
  for (const Eigen::Vector3d& p : Wall(0.005, &rng)) {
    if (p.y() < -0.95 && p.z() < -0.79) few.push_back(p);
  }
  ASSERT_EQ(few.size(), 33u);
  const ScanPlanes small(few, options);
  EXPECT_GE(small.plane_rms_limit(), options.min_plane_rms_limit);
  EXPECT_LT(small.plane_rms_limit(), 0.008);
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 50; ++i) line.emplace_back(5, -1 + 0.02 * i, 0);
  EXPECT_EQ(ScanPlanes(line, options).plane_rms_limit(), options.max_plane_rms);
}

TEST(ScanPlanes, SparseCloudWithFarNeighboursHasNoPlane) {
  // The wall x = 5 sampled every metre: the 10th neighbour of any query is
  // over a metre away.
  const std::vector<Eigen::Vector3d> sparse =
      GridOnPlane(Eigen::Vector3d(5, -5, -5), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(),
                  11, 11, 1.0, 0, nullptr);
  const Eigen::Vector3d query(4.95, 0.1, 0.1);  // 0.15 m from the point (5, 0, 0)
  EXPECT_FALSE(ScanPlanes(sparse, ScanPlanesOptions()).NearestPlane(query, 1).has_value());
  ScanPlanesOptions wide;
  wide.max_patch_radius = 3;
  const std::optional<PlanePatch> patch = ScanPlanes(sparse, wide).NearestPlane(query, 1);
  ASSERT_TRUE(patch.has_value());
  EXPECT_LT(AngleDeg(patch->normal, Eigen::Vector3d(-1, 0, 0)), 1e-6);
}

TEST(ScanPlanes, PointsOnOneLineHaveNoPlane) {
  // A single scan line across the wall: every plane containing it fits.
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 50; ++i) line.emplace_back(5, -0.5 + 0.02 * i, 0.3);
  const ScanPlanes planes(line, ScanPlanesOptions());
  EXPECT_EQ(planes.NumPoints(), 50u);
  EXPECT_FALSE(planes.NearestPlane(Eigen::Vector3d(4.98, 0, 0.3), 0.1).has_value());
}

TEST(ScanPlanes, SmallScanMakesOnePatchOfAllItsPoints) {
  const std::vector<Eigen::Vector3d> five = {{5, 0, 0}, {5, 0.1, 0}, {5, 0, 0.1}, {5, 0.1, 0.1},
                                             {5, 0.05, 0.05}};
  const std::optional<PlanePatch> patch =
      ScanPlanes(five, ScanPlanesOptions()).NearestPlane(Eigen::Vector3d(4.9, 0, 0), 0.2);
  ASSERT_TRUE(patch.has_value());
  EXPECT_EQ(patch->num_points, 5);
  // The points are kept in float: 0.1 and 0.05 to about 1e-9 m.
  EXPECT_LT((patch->center - Eigen::Vector3d(5, 0.05, 0.05)).norm(), 1e-8);
  // Two points make no plane.
  const ScanPlanes two({{5, 0, 0}, {5, 0.1, 0}}, ScanPlanesOptions());
  EXPECT_EQ(two.NumPoints(), 2u);
  EXPECT_FALSE(two.NearestPlane(Eigen::Vector3d(5, 0, 0), 1).has_value());
}

TEST(ScanPlanes, OnlyFinitePointsWithinRangeAreIndexed) {
  ScanPlanesOptions options;
  options.min_range = 0.5;
  options.max_range = 16;
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  // The robot's own body: a plate 0.2 m below the sensor.
  std::vector<Eigen::Vector3d> points =
      GridOnPlane(Eigen::Vector3d(-0.1, -0.1, -0.2), Eigen::Vector3d::UnitX(),
                  Eigen::Vector3d::UnitY(), 11, 11, 0.02, 0, nullptr);
  const std::vector<Eigen::Vector3d> kept = {
      {0, 0, 0.5},  // exactly min_range
      {0, 3, 4},    // 5 m
      {16, 0, 0},   // exactly max_range
  };
  const std::vector<Eigen::Vector3d> dropped = {
      {0, 0, 0.49}, {0, 0, 16.01}, {nan, 1, 1}, {inf, 1, 1}, {1, -inf, 1}, {nan, nan, nan}};
  points.insert(points.end(), kept.begin(), kept.end());
  points.insert(points.end(), dropped.begin(), dropped.end());
  const ScanPlanes planes(points, options);
  EXPECT_EQ(planes.NumPoints(), kept.size());
  // The plate is not a plane of the scan: the nearest indexed point is
  // 0.7 m from its middle.
  EXPECT_FALSE(planes.NearestPlane(Eigen::Vector3d(0, 0, -0.2), 0.5).has_value());
}

TEST(ScanPlanes, EmptyScanHasNoPlanesAndNoKeyPoints) {
  const ScanPlanes empty({}, ScanPlanesOptions());
  EXPECT_EQ(empty.NumPoints(), 0u);
  EXPECT_FALSE(empty.NearestPlane(Eigen::Vector3d(1, 0, 0), 100).has_value());
  EXPECT_TRUE(empty.SampleKeyPoints(0.5, 100, 1).empty());
  // Everything out of range is as empty.
  const ScanPlanes filtered({{0, 0, 0.1}, {100, 0, 0}}, ScanPlanesOptions());
  EXPECT_EQ(filtered.NumPoints(), 0u);
  EXPECT_FALSE(filtered.NearestPlane(Eigen::Vector3d(0, 0, 0.1), 100).has_value());
}

TEST(ScanPlanes, ConcurrentQueriesGiveTheSerialAnswers) {
  std::mt19937 rng(11);
  const ScanPlanes planes(Wall(/*noise=*/0.005, &rng), ScanPlanesOptions());
  std::vector<Eigen::Vector3d> queries;
  std::uniform_real_distribution<double> uniform(-0.9, 0.9);
  for (int i = 0; i < 2000; ++i) queries.emplace_back(4.97, uniform(rng), uniform(rng));
  std::vector<std::optional<PlanePatch>> serial;
  for (const Eigen::Vector3d& q : queries) serial.push_back(planes.NearestPlane(q, 0.1));
  constexpr int kThreads = 4;
  std::vector<std::vector<std::optional<PlanePatch>>> parallel(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (const Eigen::Vector3d& q : queries) parallel[t].push_back(planes.NearestPlane(q, 0.1));
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (int t = 0; t < kThreads; ++t) {
    ASSERT_EQ(parallel[t].size(), serial.size());
    for (size_t i = 0; i < serial.size(); ++i) {
      ASSERT_EQ(parallel[t][i].has_value(), serial[i].has_value()) << i;
      if (!serial[i]) continue;
      EXPECT_EQ(parallel[t][i]->center, serial[i]->center) << i;
      EXPECT_EQ(parallel[t][i]->normal, serial[i]->normal) << i;
    }
  }
}

// A scene for the key points: the wall x = 5.25 (|y| <= 3, z in [-0.98, 2))
// and the ground z = -1.25 (x in [0.5, 4.9], |y| <= 3), 2 cm grids with 5 mm
// noise. Both lie mid-voxel for 0.5 m voxels and no voxel holds both, so
// every 0.5 m voxel with points has a key point of one surface: 12 x 6 wall
// voxels and 9 x 12 ground ones.
constexpr size_t kSceneVoxels = 12 * 6 + 9 * 12;

std::vector<Eigen::Vector3d> WallAndGround() {
  std::mt19937 rng(3);
  std::vector<Eigen::Vector3d> points =
      GridOnPlane(Eigen::Vector3d(5.25, -3, -0.98), Eigen::Vector3d::UnitY(),
                  Eigen::Vector3d::UnitZ(), 300, 149, 0.02, 0.005, &rng);
  const std::vector<Eigen::Vector3d> ground =
      GridOnPlane(Eigen::Vector3d(0.5, -3, -1.25), Eigen::Vector3d::UnitX(),
                  Eigen::Vector3d::UnitY(), 221, 300, 0.02, 0.005, &rng);
  points.insert(points.end(), ground.begin(), ground.end());
  return points;
}

std::array<int64_t, 3> Voxel(const Eigen::Vector3d& p, double spacing) {
  return {static_cast<int64_t>(std::floor(p.x() / spacing)),
          static_cast<int64_t>(std::floor(p.y() / spacing)),
          static_cast<int64_t>(std::floor(p.z() / spacing))};
}

std::set<std::array<double, 3>> PointSet(const std::vector<ScanPlanes::KeyPoint>& key_points) {
  std::set<std::array<double, 3>> set;
  for (const ScanPlanes::KeyPoint& k : key_points) {
    set.insert({k.point.x(), k.point.y(), k.point.z()});
  }
  return set;
}

TEST(ScanPlanes, KeyPointsAreOnePerVoxelWithTheirSurfaceNormal) {
  const ScanPlanes planes(WallAndGround(), WideOptions());
  const double spacing = 0.5;
  const std::vector<ScanPlanes::KeyPoint> all = planes.SampleKeyPoints(spacing, 100000, 1);
  EXPECT_EQ(all.size(), kSceneVoxels);
  std::set<std::array<int64_t, 3>> voxels;
  for (const ScanPlanes::KeyPoint& k : all) {
    EXPECT_TRUE(voxels.insert(Voxel(k.point, spacing)).second) << "two key points in a voxel";
    const bool on_wall = std::abs(k.point.x() - 5.25) < std::abs(k.point.z() + 1.25);
    const Eigen::Vector3d true_normal =
        on_wall ? Eigen::Vector3d(-1, 0, 0) : Eigen::Vector3d(0, 0, 1);
    EXPECT_LT(AngleDeg(k.plane.normal, true_normal), /*max_error_deg=*/2.0) << k.point.transpose();
    EXPECT_EQ(k.plane.num_points, 300);
    // The plane the key point brings is its own NearestPlane.
    const std::optional<PlanePatch> own = planes.NearestPlane(k.point, spacing);
    ASSERT_TRUE(own.has_value());
    EXPECT_EQ(own->center, k.plane.center);
  }
  // Uncapped, the seed plays no part.
  EXPECT_EQ(PointSet(planes.SampleKeyPoints(spacing, 100000, 99)), PointSet(all));
}

TEST(ScanPlanes, KeyPointsAreCappedBySeededSubsample) {
  const ScanPlanes planes(WallAndGround(), WideOptions());
  const double spacing = 0.5;
  const std::set<std::array<double, 3>> all = PointSet(planes.SampleKeyPoints(spacing, 100000, 1));
  ASSERT_EQ(all.size(), kSceneVoxels);

  const std::vector<ScanPlanes::KeyPoint> a = planes.SampleKeyPoints(spacing, 50, 42);
  const std::vector<ScanPlanes::KeyPoint> again = planes.SampleKeyPoints(spacing, 50, 42);
  const std::vector<ScanPlanes::KeyPoint> b = planes.SampleKeyPoints(spacing, 50, 43);
  ASSERT_EQ(a.size(), 50u);
  ASSERT_EQ(b.size(), 50u);
  // The same seed: the same points in the same order with the same planes.
  ASSERT_EQ(again.size(), a.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(again[i].point, a[i].point);
    EXPECT_EQ(again[i].plane.normal, a[i].plane.normal);
  }
  // Another seed: another subset. Both are drawn from all key points, and
  // from both surfaces (72 wall and 108 ground voxels; 50 draws missing one
  // surface is below 1e-9).
  EXPECT_NE(PointSet(a), PointSet(b));
  for (const auto* sample : {&a, &b}) {
    int wall = 0;
    for (const ScanPlanes::KeyPoint& k : *sample) {
      EXPECT_EQ(all.count({k.point.x(), k.point.y(), k.point.z()}), 1u);
      if (std::abs(k.point.x() - 5.25) < 0.1) ++wall;
    }
    EXPECT_GT(wall, 0);
    EXPECT_LT(wall, 50);
  }
  EXPECT_TRUE(planes.SampleKeyPoints(spacing, 0, 42).empty());
  EXPECT_THROW(planes.SampleKeyPoints(0, 50, 42), std::invalid_argument);
  EXPECT_THROW(planes.SampleKeyPoints(-0.5, 50, 42), std::invalid_argument);
  EXPECT_THROW(planes.SampleKeyPoints(std::nan(""), 50, 42), std::invalid_argument);
}

TEST(ScanPlanesOptions, BadValuesAreRejectedNamingTheOption) {
  std::string error;
  EXPECT_TRUE(ScanPlanesOptions().Check(&error)) << error;
  struct Case {
    const char* option;
    void (*set)(ScanPlanesOptions*);
  };
  const Case cases[] = {
      {"num_neighbours", [](ScanPlanesOptions* o) { o->num_neighbours = 2; }},
      {"num_neighbours", [](ScanPlanesOptions* o) { o->num_neighbours = -5; }},
      {"max_patch_radius", [](ScanPlanesOptions* o) { o->max_patch_radius = 0; }},
      {"max_patch_radius", [](ScanPlanesOptions* o) { o->max_patch_radius = std::nan(""); }},
      {"max_plane_rms", [](ScanPlanesOptions* o) { o->max_plane_rms = -0.01; }},
      {"max_plane_rms_quantile", [](ScanPlanesOptions* o) { o->max_plane_rms_quantile = 0; }},
      {"max_plane_rms_quantile",
       [](ScanPlanesOptions* o) { o->max_plane_rms_quantile = 1.01; }},
      {"max_plane_rms_quantile",
       [](ScanPlanesOptions* o) { o->max_plane_rms_quantile = std::nan(""); }},
      {"min_plane_rms_limit", [](ScanPlanesOptions* o) { o->min_plane_rms_limit = 0; }},
      {"min_range", [](ScanPlanesOptions* o) { o->min_range = 0; }},
      {"max_range",
       [](ScanPlanesOptions* o) { o->max_range = std::numeric_limits<double>::infinity(); }},
      {"min_range", [](ScanPlanesOptions* o) { o->min_range = o->max_range = 5; }},
      {"min_range", [](ScanPlanesOptions* o) { o->min_range = 10, o->max_range = 5; }},
  };
  for (const Case& c : cases) {
    ScanPlanesOptions options;
    c.set(&options);
    error.clear();
    EXPECT_FALSE(options.Check(&error)) << c.option;
    EXPECT_NE(error.find(c.option), std::string::npos) << error;
    EXPECT_FALSE(options.Check(nullptr));
    EXPECT_THROW(ScanPlanes({{5, 0, 0}}, options), std::invalid_argument) << c.option;
  }
}

}  // namespace
}  // namespace colmap_lidar
