// The one voxel key: floor per coordinate, no wrap-around, a hash and an
// order that agree with equality.
#include "lidar/cell_key.h"

#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <unordered_set>

#include <gtest/gtest.h>

namespace colmap_lidar {
namespace {

TEST(CellKey, KeysAreTheFloorOfEachCoordinateAndCentresLieInTheirCells) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> coordinate(-500, 500);
  for (double side : {0.05, 0.1, 0.3, 1.0}) {
    for (int k = 0; k < 2000; ++k) {
      const Eigen::Vector3d p(coordinate(rng), coordinate(rng), coordinate(rng));
      const std::optional<CellKey> key = CellKeyOf(p, side);
      ASSERT_TRUE(key.has_value());
      for (int a = 0; a < 3; ++a) EXPECT_EQ((*key)[a], static_cast<int32_t>(std::floor(p[a] / side)));
      EXPECT_EQ(CellKeyOfBounded(p, side), *key);
      EXPECT_EQ(CellKeyOf(CellCenter(*key, side), side), key);
    }
  }
  EXPECT_EQ(CellKeyOf(Eigen::Vector3d(-0.01, 0, 0.099), 0.1), CellKey(-1, 0, 0));
}

// The merged cloud's key packed 21 bits per axis and wrapped: two points
// 2^21 cells apart shared a voxel. Keys now differ wherever cells do, and a
// point beyond int32 cells (or not finite) has none.
TEST(CellKey, FarApartCellsNeverShareAKeyAndOutOfRangePointsHaveNone) {
  const double side = 0.05;
  const Eigen::Vector3d a(1.0, 2.0, 3.0);
  const Eigen::Vector3d b = a + Eigen::Vector3d((1 << 21) * side, 0, 0);  // 104.9 km on
  ASSERT_TRUE(CellKeyOf(a, side) && CellKeyOf(b, side));
  EXPECT_NE(*CellKeyOf(a, side), *CellKeyOf(b, side));
  const double beyond = 3.0 * side * static_cast<double>(std::numeric_limits<int32_t>::max());
  EXPECT_FALSE(CellKeyOf(Eigen::Vector3d(beyond, 0, 0), side).has_value());
  EXPECT_FALSE(CellKeyOf(Eigen::Vector3d(0, -beyond, 0), side).has_value());
  EXPECT_FALSE(CellKeyOf(Eigen::Vector3d(0, 0, std::nan("")), side).has_value());
  EXPECT_FALSE(
      CellKeyOf(Eigen::Vector3d(std::numeric_limits<double>::infinity(), 0, 0), side).has_value());
}

TEST(CellKey, HashAndOrderAgreeWithEquality) {
  std::mt19937 rng(6);
  std::uniform_int_distribution<int32_t> index(-3, 3);
  std::unordered_set<CellKey, CellKeyHash> hashed;
  std::set<CellKey, CellKeyLess> ordered;
  std::set<std::array<int32_t, 3>> reference;
  for (int k = 0; k < 5000; ++k) {
    const CellKey key(index(rng), index(rng), index(rng));
    hashed.insert(key);
    ordered.insert(key);
    reference.insert({key.x(), key.y(), key.z()});
  }
  EXPECT_EQ(hashed.size(), reference.size());
  ASSERT_EQ(ordered.size(), reference.size());
  auto it = reference.begin();
  for (const CellKey& key : ordered) {
    EXPECT_EQ((std::array<int32_t, 3>{key.x(), key.y(), key.z()}), *it);
    ++it;
  }
}

}  // namespace
}  // namespace colmap_lidar
