#include "lidar/occupancy_grid.h"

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
