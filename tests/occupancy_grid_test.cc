#include "lidar/occupancy_grid.h"
#include "lidar/octomap_grid.h"

#include <cmath>

#include <gtest/gtest.h>

namespace colmap_lidar {
namespace {

Eigen::Isometry3d Pose(double yaw, const Eigen::Vector3d& t) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  pose.translation() = t;
  return pose;
}

// The paper's Fig. 7: ten occupied source cells (0-9) moved into the target
// grid; 0 and 1 land on unknown cells, 2-8 on occupied ones, 9 on a free one:
// r_c = 7 / 8.
TEST(ConsistencyRatio, PaperFigureSevenGivesSevenEighths) {
  const double resolution = 0.1;
  VoxelGrid source(resolution), target(resolution);
  const Eigen::Isometry3d target_from_source = Pose(M_PI / 2, Eigen::Vector3d(1.03, -0.41, 0.2));
  for (int i = 0; i < 10; ++i) {
    const CellKey key(i, 3, 0);
    source.Set(key, CellState::kOccupied);
    const CellKey landing = target.KeyOf(target_from_source * source.CenterOf(key));
    if (i >= 2 && i <= 8) target.Set(landing, CellState::kOccupied);
    if (i == 9) target.Set(landing, CellState::kFree);
  }
  // Free source cells play no part.
  source.Set(CellKey(0, 0, 0), CellState::kFree);
  const ConsistencyRatio r = ComputeConsistencyRatio(source, target, target_from_source);
  EXPECT_EQ(r.confirmed, 7u);
  EXPECT_EQ(r.known, 8u);
  EXPECT_DOUBLE_EQ(r.ratio, 7.0 / 8.0);
}

TEST(ConsistencyRatio, UnknownTargetCellsAreLeftOutOfTheDenominator) {
  VoxelGrid source(0.1), target(0.1);
  for (int i = 0; i < 5; ++i) source.Set(CellKey(i, 0, 0), CellState::kOccupied);
  ConsistencyRatio r = ComputeConsistencyRatio(source, target, Eigen::Isometry3d::Identity());
  EXPECT_EQ(r.known, 0u);
  EXPECT_EQ(r.ratio, 0.0);
  // One known cell, free: ratio 0 of 1; then occupied: 1 of 1.
  target.Set(CellKey(2, 0, 0), CellState::kFree);
  r = ComputeConsistencyRatio(source, target, Eigen::Isometry3d::Identity());
  EXPECT_EQ(r.known, 1u);
  EXPECT_EQ(r.confirmed, 0u);
  target.Set(CellKey(2, 0, 0), CellState::kOccupied);
  r = ComputeConsistencyRatio(source, target, Eigen::Isometry3d::Identity());
  EXPECT_EQ(r.ratio, 1.0);
}

// The cross-check of the paper: the ratio is not symmetric, which is why
// both directions must pass.
TEST(ConsistencyRatio, BothDirectionsDifferWhereOneGridSeesMore) {
  VoxelGrid a(0.2), b(0.2);
  for (int i = 0; i < 4; ++i) {
    a.Set(CellKey(i, 0, 0), CellState::kOccupied);
    b.Set(CellKey(i, 0, 0), CellState::kOccupied);
  }
  // b has 4 more occupied cells where a knows the space is free.
  for (int i = 4; i < 8; ++i) {
    a.Set(CellKey(i, 0, 0), CellState::kFree);
    b.Set(CellKey(i, 0, 0), CellState::kOccupied);
  }
  const Eigen::Isometry3d identity = Eigen::Isometry3d::Identity();
  EXPECT_DOUBLE_EQ(ComputeConsistencyRatio(a, b, identity).ratio, 1.0);
  EXPECT_DOUBLE_EQ(ComputeConsistencyRatio(b, a, identity).ratio, 0.5);
}

TEST(VoxelGrid, KeysFloorNegativeCoordinatesAndCentresAreMidCell) {
  const VoxelGrid grid(0.1);
  EXPECT_EQ(grid.KeyOf(Eigen::Vector3d(-0.05, 0.05, 0.15)), CellKey(-1, 0, 1));
  EXPECT_LT((grid.CenterOf(CellKey(-1, 0, 1)) - Eigen::Vector3d(-0.05, 0.05, 0.15)).norm(), 1e-12);
  EXPECT_THROW(VoxelGrid(0.0), std::invalid_argument);
  EXPECT_THROW(VoxelGrid(-1.0), std::invalid_argument);
}

TEST(VoxelGrid, StatesAreSetAndCounted) {
  VoxelGrid grid(0.5);
  grid.Set(CellKey(1, 2, 3), CellState::kOccupied);
  grid.Set(CellKey(1, 2, 4), CellState::kFree);
  grid.Set(CellKey(1, 2, 5), CellState::kFree);
  EXPECT_EQ(grid.StateOf(CellKey(1, 2, 3)), CellState::kOccupied);
  EXPECT_EQ(grid.StateOf(CellKey(0, 0, 0)), CellState::kUnknown);
  EXPECT_EQ(grid.NumCells(CellState::kFree), 2u);
  grid.Set(CellKey(1, 2, 4), CellState::kUnknown);
  EXPECT_EQ(grid.NumCells(CellState::kFree), 1u);
  ASSERT_EQ(grid.OccupiedCenters().size(), 1u);
  EXPECT_LT((grid.OccupiedCenters()[0] - Eigen::Vector3d(0.75, 1.25, 1.75)).norm(), 1e-12);
}

}  // namespace
}  // namespace colmap_lidar

namespace colmap_lidar {
namespace {

// A scan of the wall x = 5.03 (|y|, |z| <= 2, world frame; off the cell
// boundaries, as real surfaces are) from a sensor at
// `sensor` (axes aligned with the world), in the sensor's frame.
std::vector<Eigen::Vector3d> WallScan(const Eigen::Vector3d& sensor) {
  std::vector<Eigen::Vector3d> points;
  for (double az = -60; az <= 60; az += 0.2) {
    for (double el = -40; el <= 40; el += 0.2) {
      const double a = az * M_PI / 180, e = el * M_PI / 180;
      const Eigen::Vector3d d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
      const double t = (5.03 - sensor.x()) / d.x();
      const Eigen::Vector3d hit = sensor + t * d;
      if (std::abs(hit.y()) <= 2 && std::abs(hit.z()) <= 2) points.push_back(hit - sensor);
    }
  }
  return points;
}

TEST(ScanOccupancyGrid, CellsAreOccupiedFreeOrUnknownAsTheBeamsSay) {
  const ScanOccupancyGrid grid(WallScan(Eigen::Vector3d::Zero()), ScanGridOptions());
  EXPECT_GT(grid.NumOccupied(), 1000u);
  EXPECT_EQ(grid.StateAt(Eigen::Vector3d(5.0, 0.0, 0.0)), CellState::kOccupied);
  EXPECT_EQ(grid.StateAt(Eigen::Vector3d(2.5, 0.0, 0.0)), CellState::kFree);
  EXPECT_EQ(grid.StateAt(Eigen::Vector3d(3.0, 1.0, 0.5)), CellState::kFree);
  EXPECT_EQ(grid.StateAt(Eigen::Vector3d(7.0, 0.0, 0.0)), CellState::kUnknown);   // behind
  EXPECT_EQ(grid.StateAt(Eigen::Vector3d(0.0, 5.0, 0.0)), CellState::kUnknown);   // no return
  EXPECT_EQ(grid.StateAt(Eigen::Vector3d(-3.0, 0.0, 0.0)), CellState::kUnknown);
  EXPECT_EQ(grid.StateAt(Eigen::Vector3d(40.0, 0.0, 0.0)), CellState::kUnknown);  // out of range
  ScanGridOptions bad;
  bad.resolution = 0;
  EXPECT_THROW(ScanOccupancyGrid({}, bad), std::invalid_argument);
  // An empty scan knows nothing.
  const ScanOccupancyGrid empty({}, ScanGridOptions());
  EXPECT_EQ(empty.StateAt(Eigen::Vector3d(1, 0, 0)), CellState::kUnknown);
}

// Two scans of the wall from sensors 1 m apart agree under the true motion
// and disagree under a wrong one, in both directions.
TEST(ScanOccupancyGrid, ConsistencyRatioSeparatesTrueAndWrongMotions) {
  const Eigen::Vector3d sensor_a(0, 0, 0), sensor_b(0.37, 1.0, 0.1);
  const ScanOccupancyGrid a(WallScan(sensor_a), ScanGridOptions());
  const ScanOccupancyGrid b(WallScan(sensor_b), ScanGridOptions());
  Eigen::Isometry3d b_from_a = Eigen::Isometry3d::Identity();
  b_from_a.translation() = sensor_a - sensor_b;
  const double ab = ComputeConsistencyRatio(a, b, b_from_a).ratio;
  const double ba = ComputeConsistencyRatio(b, a, b_from_a.inverse()).ratio;
  EXPECT_GT(ab, 0.9);
  EXPECT_GT(ba, 0.9);
  // Half a metre too far towards the wall: a's wall lands in b's free space.
  Eigen::Isometry3d wrong = b_from_a;
  wrong.translation().x() -= 0.5;
  EXPECT_LT(ComputeConsistencyRatio(a, b, wrong).ratio, 0.3);
  EXPECT_LT(ComputeConsistencyRatio(b, a, wrong.inverse()).ratio, 0.3);
}

}  // namespace
}  // namespace colmap_lidar


namespace colmap_lidar {
namespace {

// The fast grid against a plain OctoMap build of the same scans: the same
// verdicts on the true and a wrong motion, and mostly the same cell states.
TEST(ScanOccupancyGrid, AgreesWithAPlainOctomapBuild) {
  const Eigen::Vector3d sensor_a(0, 0, 0), sensor_b(0.37, 1.0, 0.1);
  const std::vector<Eigen::Vector3d> scan_a = WallScan(sensor_a), scan_b = WallScan(sensor_b);
  const ScanGridOptions options;
  const ScanOccupancyGrid fast_a(scan_a, options), fast_b(scan_b, options);
  const OctomapGrid octo_a(scan_a, options.resolution, options.max_range);
  const OctomapGrid octo_b(scan_b, options.resolution, options.max_range);
  Eigen::Isometry3d b_from_a = Eigen::Isometry3d::Identity();
  b_from_a.translation() = sensor_a - sensor_b;
  Eigen::Isometry3d wrong = b_from_a;
  wrong.translation().x() -= 0.5;
  for (const Eigen::Isometry3d& motion : {b_from_a, wrong}) {
    const double fast = ComputeConsistencyRatio(fast_a, fast_b, motion).ratio;
    const double octo = ComputeConsistencyRatio(octo_a, octo_b, motion).ratio;
    EXPECT_EQ(fast > 0.6, octo > 0.6) << "fast " << fast << ", octomap " << octo;
    EXPECT_NEAR(fast, octo, /*max_ratio_difference=*/0.15);
  }
  // Cell states on a lattice through the scanned volume.
  int same = 0, total = 0;
  for (double x = 0.55; x < 8; x += 0.3) {
    for (double y = -3; y < 3; y += 0.3) {
      for (double z = -2.5; z < 2.5; z += 0.3) {
        const Eigen::Vector3d p(x, y, z);
        ++total;
        same += fast_a.StateAt(p) == octo_a.StateAt(p) ? 1 : 0;
      }
    }
  }
  EXPECT_GT(static_cast<double>(same) / total, /*min_agreement=*/0.9) << same << "/" << total;
}

}  // namespace
}  // namespace colmap_lidar
