#include "lidar/occupancy_grid.h"
#include "lidar/octomap_grid.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <string>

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
  const OctomapGrid octo_a(scan_a, options.resolution, options.EffectiveMaxRange());
  const OctomapGrid octo_b(scan_b, options.resolution, options.EffectiveMaxRange());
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

namespace colmap_lidar {
namespace {

using Key3 = std::array<int32_t, 3>;

CellKey ToCellKey(const Key3& k) { return CellKey(k[0], k[1], k[2]); }

// The key set against std::set on keys clustered around a few centres
// (many duplicates, neighbours sharing and straddling blocks, negative
// coordinates, the ends of the range) and spread over the whole range.
TEST(CellKeySet, AgreesWithAStdSetOnRandomKeys) {
  std::mt19937 rng(7);
  const int32_t lo = CellKeySet::kMinCoordinate, hi = CellKeySet::kMaxCoordinate;
  const std::vector<Key3> centres = {{0, 0, 0},
                                     {-3, -17, 5},
                                     {lo + 4, hi - 4, -9000},
                                     {hi - 6, lo + 2, hi - 3},
                                     {-40000, 123, 77}};
  std::uniform_int_distribution<int> centre_index(0, static_cast<int>(centres.size()) - 1);
  std::uniform_int_distribution<int32_t> offset(-12, 12), anywhere(lo, hi);
  auto random_key = [&]() -> Key3 {
    if (rng() % 4 == 0) return {anywhere(rng), anywhere(rng), anywhere(rng)};
    Key3 k = centres[static_cast<size_t>(centre_index(rng))];
    for (int32_t& c : k) c = std::clamp(c + offset(rng), lo, hi);
    return k;
  };
  CellKeySet set;
  std::set<Key3> reference;
  for (int i = 0; i < 60000; ++i) {
    const Key3 k = random_key();
    ASSERT_EQ(set.Insert(ToCellKey(k)), reference.insert(k).second) << i;
  }
  EXPECT_EQ(set.size(), reference.size());
  EXPECT_LT(reference.size(), 50000u);  // the clusters gave duplicates
  size_t found = 0;
  for (int i = 0; i < 60000; ++i) {
    const Key3 k = random_key();
    const bool expected = reference.count(k) == 1;
    ASSERT_EQ(set.Contains(ToCellKey(k)), expected) << k[0] << " " << k[1] << " " << k[2];
    found += expected ? 1 : 0;
  }
  EXPECT_GT(found, 10000u);
  for (const Key3& k : reference) ASSERT_TRUE(set.Contains(ToCellKey(k)));
  // Keys(): every key once, the keys of one 8 x 8 x 8 block in one run.
  const std::vector<CellKey> keys = set.Keys();
  ASSERT_EQ(keys.size(), reference.size());
  std::set<Key3> listed, finished_blocks;
  auto block_of = [](const CellKey& k) {
    return Key3{k.x() >> 3, k.y() >> 3, k.z() >> 3};  // arithmetic shift: floor(k / 8)
  };
  for (size_t i = 0; i < keys.size(); ++i) {
    listed.insert({keys[i].x(), keys[i].y(), keys[i].z()});
    if (i > 0 && block_of(keys[i]) != block_of(keys[i - 1])) {
      ASSERT_TRUE(finished_blocks.insert(block_of(keys[i - 1])).second) << "block split at " << i;
    }
  }
  EXPECT_EQ(listed, reference);
  EXPECT_EQ(finished_blocks.count(block_of(keys.back())), 0u);
}

TEST(CellKeySet, KeysOutsideTheRangeThrowOnInsertAndAreNeverContained) {
  const int32_t lo = CellKeySet::kMinCoordinate, hi = CellKeySet::kMaxCoordinate;
  EXPECT_EQ(lo, -(1 << 20));
  EXPECT_EQ(hi, (1 << 20) - 1);
  CellKeySet set;
  EXPECT_TRUE(set.Insert(CellKey(lo, lo, lo)));
  EXPECT_TRUE(set.Insert(CellKey(hi, hi, hi)));
  EXPECT_FALSE(set.Insert(CellKey(hi, hi, hi)));
  EXPECT_THROW(set.Insert(CellKey(hi + 1, 0, 0)), std::out_of_range);
  EXPECT_THROW(set.Insert(CellKey(0, lo - 1, 0)), std::out_of_range);
  EXPECT_THROW(set.Insert(CellKey(0, 0, std::numeric_limits<int32_t>::max())), std::out_of_range);
  EXPECT_EQ(set.size(), 2u);
  EXPECT_TRUE(set.Contains(CellKey(lo, lo, lo)));
  EXPECT_TRUE(set.Contains(CellKey(hi, hi, hi)));
  // Keys one range width (2^21) away would share packed bits if the
  // coordinates were not range-checked.
  EXPECT_FALSE(set.Contains(CellKey(lo + (1 << 21), lo, lo)));
  EXPECT_FALSE(set.Contains(CellKey(hi, hi, hi - (1 << 21))));
  EXPECT_FALSE(set.Contains(CellKey(std::numeric_limits<int32_t>::min(), 0, 0)));
  EXPECT_TRUE(CellKeySet::InRange(CellKey(lo, 0, hi)));
  EXPECT_FALSE(CellKeySet::InRange(CellKey(lo, 0, hi + 1)));
}

// Bins by atan2 and asin, as the range image was first binned: azimuth from
// -180 degrees and elevation from -90 degrees in steps of 360 / A and 180 / E,
// floor(angle / step), a direction within 1e-9 rad of an edge put into the
// bin starting there (atan2(1, 1) need not round to the edge). `margin` is
// set to the angle (radians) to the nearest edge.
int TrigBinOf(const Eigen::Vector3d& d, int num_azimuth, int num_elevation, double* margin) {
  const double azimuth = std::atan2(d.y(), d.x()) + M_PI;
  const double elevation = std::asin(std::clamp(d.z() / d.norm(), -1.0, 1.0)) + M_PI / 2;
  const double azimuth_step = 2 * M_PI / num_azimuth, elevation_step = M_PI / num_elevation;
  const double a = azimuth / azimuth_step, e = elevation / elevation_step;
  const double azimuth_margin = std::abs(a - std::round(a)) * azimuth_step;
  const double elevation_margin = std::abs(e - std::round(e)) * elevation_step;
  *margin = std::min(azimuth_margin, elevation_margin);
  const int ai = static_cast<int>(azimuth_margin < 1e-9 ? std::round(a) : std::floor(a));
  const int ei = static_cast<int>(elevation_margin < 1e-9 ? std::round(e) : std::floor(e));
  return std::min(num_elevation - 1, ei) * num_azimuth + std::min(num_azimuth - 1, ai);
}

TEST(RangeImageBinning, BinsAreTheTrigonometricOnesAndNoWiderThanTheResolution) {
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> scale(1e-3, 50);
  for (const double resolution_deg : {0.5, 0.7, 1.0, 3.0, 10.0}) {
    const RangeImageBinning binning(resolution_deg);
    const int steps = static_cast<int>(std::ceil(45 / resolution_deg - 1e-9));
    ASSERT_EQ(binning.NumAzimuthBins(), 8 * steps) << resolution_deg;
    ASSERT_EQ(binning.NumElevationBins(), 4 * steps);
    ASSERT_EQ(binning.NumBins(), 32 * steps * steps);
    // The bin widths, 360 / A and 180 / E degrees, are at most the resolution.
    EXPECT_LE(360.0 / binning.NumAzimuthBins(), resolution_deg + 1e-12);
    EXPECT_LE(180.0 / binning.NumElevationBins(), resolution_deg + 1e-12);
    int compared = 0;
    for (int i = 0; i < 200000; ++i) {
      const Eigen::Vector3d d =
          scale(rng) * Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
      double margin = 0;
      const int expected =
          TrigBinOf(d, binning.NumAzimuthBins(), binning.NumElevationBins(), &margin);
      if (margin < 1e-9) continue;  // on an edge: either bin is right
      ++compared;
      ASSERT_EQ(binning.BinOf(d), expected) << resolution_deg << ": " << d.transpose();
    }
    EXPECT_GT(compared, 199000);
  }
  // 0.5 degrees: the same 720 x 360 bins as before.
  const RangeImageBinning binning(0.5);
  EXPECT_EQ(binning.NumAzimuthBins(), 720);
  EXPECT_EQ(binning.NumElevationBins(), 360);
  EXPECT_THROW(RangeImageBinning(0.0), std::invalid_argument);
  EXPECT_THROW(RangeImageBinning(-1.0), std::invalid_argument);
  EXPECT_THROW(RangeImageBinning(46.0), std::invalid_argument);
  EXPECT_THROW(RangeImageBinning(std::nan("")), std::invalid_argument);
}

// Directions on the octant boundaries (cell centres on the planes x = +-y
// are common) go where floor(angle / step) puts them: into the bin that
// starts there. +180 degrees azimuth and +90 degrees elevation fall in the
// last bins.
TEST(RangeImageBinning, OctantBoundariesGoToTheBinStartingThere) {
  const RangeImageBinning binning(0.5);  // 90 steps per octant
  const int n = 90, a = 720;
  auto bin = [&](double x, double y, double z) { return binning.BinOf(Eigen::Vector3d(x, y, z)); };
  const int horizon = 2 * n * a;  // elevation bin 180 (from 0 degrees)
  EXPECT_EQ(bin(2, 0, 0), horizon + 4 * n);      // 0 degrees
  EXPECT_EQ(bin(1.5, 1.5, 0), horizon + 5 * n);  // 45
  EXPECT_EQ(bin(0, 3, 0), horizon + 6 * n);      // 90
  EXPECT_EQ(bin(-1, 1, 0), horizon + 7 * n);     // 135
  EXPECT_EQ(bin(-1, 0, 0), horizon + 8 * n - 1);  // 180
  EXPECT_EQ(bin(-0.25, -0.25, 0), horizon + n);  // -135
  EXPECT_EQ(bin(0, -1, 0), horizon + 2 * n);     // -90
  EXPECT_EQ(bin(1, -1, 0), horizon + 3 * n);     // -45
  EXPECT_EQ(bin(1, 0, 1), 3 * n * a + 4 * n);    // elevation 45
  EXPECT_EQ(bin(1, 0, -1), n * a + 4 * n);       // elevation -45
  EXPECT_EQ(bin(0, 0, 1) / a, 4 * n - 1);        // +90: last elevation bin
  EXPECT_EQ(bin(0, 0, -1) / a, 0);               // -90
  // Just off the boundaries, on either side.
  EXPECT_EQ(bin(1, 1 - 1e-9, 0), horizon + 5 * n - 1);
  EXPECT_EQ(bin(1, 1 + 1e-9, 0), horizon + 5 * n);
  EXPECT_EQ(bin(1, -1 + 1e-9, 0), horizon + 3 * n);
  EXPECT_EQ(bin(1, -1 - 1e-9, 0), horizon + 3 * n - 1);
}

// Beams fired at whole multiples of the step, as the generator's LiDAR
// fires them, lie on bin edges up to rounding: each goes to the bin that
// starts there (atan2 and asin would round some of them into the bin below).
TEST(RangeImageBinning, DirectionsOnBinEdgesGoToTheBinStartingThere) {
  for (const double resolution_deg : {0.5, 0.9}) {
    const RangeImageBinning binning(resolution_deg);
    const int num_azimuth = binning.NumAzimuthBins(), num_elevation = binning.NumElevationBins();
    const double step = M_PI / num_elevation;  // radians, both ways
    for (int i = 0; i < num_azimuth; ++i) {
      for (int j = 1; j < num_elevation; ++j) {
        const double azimuth = -M_PI + i * step, elevation = -M_PI / 2 + j * step;
        const Eigen::Vector3d d(std::cos(elevation) * std::cos(azimuth),
                                std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
        ASSERT_EQ(binning.BinOf(3.7 * d), j * num_azimuth + i)
            << resolution_deg << ": azimuth step " << i << ", elevation step " << j;
      }
    }
  }
}

// The scan grid as the header defines it, written plainly: occupied cells in
// a std::set, the range image binned by atan2 and asin.
class ReferenceScanGrid {
 public:
  ReferenceScanGrid(const std::vector<Eigen::Vector3d>& points, const ScanGridOptions& options)
      : options_(options),
        num_azimuth_(8 * static_cast<int>(std::ceil(45 / options.angular_resolution_deg - 1e-9))),
        num_elevation_(num_azimuth_ / 2),
        max_range_(static_cast<size_t>(num_azimuth_) * num_elevation_, 0.f) {
    for (const Eigen::Vector3d& p : points) {
      const double range = p.norm();
      if (!std::isfinite(range) || range > options.max_range || range < 1e-6) continue;
      occupied_.insert(KeyOf(p));
      double margin = 0;
      const int bin_index = TrigBinOf(p, num_azimuth_, num_elevation_, &margin);
      float& bin = max_range_[static_cast<size_t>(bin_index)];
      bin = std::max(bin, static_cast<float>(range));
    }
  }
  Key3 KeyOf(const Eigen::Vector3d& p) const {
    return {static_cast<int32_t>(std::floor(p.x() / options_.resolution)),
            static_cast<int32_t>(std::floor(p.y() / options_.resolution)),
            static_cast<int32_t>(std::floor(p.z() / options_.resolution))};
  }
  CellState StateAt(const Eigen::Vector3d& p) const {
    const Key3 key = KeyOf(p);
    if (occupied_.count(key)) return CellState::kOccupied;
    const Eigen::Vector3d center =
        (Eigen::Vector3d(key[0], key[1], key[2]) + Eigen::Vector3d::Constant(0.5)) *
        options_.resolution;
    const double distance = center.norm();
    if (distance > options_.max_range) return CellState::kUnknown;
    double margin = 0;
    const float measured =
        max_range_[static_cast<size_t>(TrigBinOf(center, num_azimuth_, num_elevation_, &margin))];
    // The free range rounded down to the grid's 16-bit steps, as the grid
    // keeps it.
    const double step = (options_.EffectiveMaxRange() + 2 * options_.resolution) / 65535;
    const double free_range =
        std::clamp(std::floor((measured - options_.resolution) / step), 0.0, 65535.0) * step;
    return free_range > distance ? CellState::kFree : CellState::kUnknown;
  }
  const std::set<Key3>& occupied() const { return occupied_; }

 private:
  ScanGridOptions options_;
  int num_azimuth_, num_elevation_;
  std::vector<float> max_range_;
  std::set<Key3> occupied_;
};

// A scan from `sensor` of a room (walls x = -6, 9; y = -4, 5; floor z = -1.5,
// ceiling z = 3), in random directions, some without a return; in the
// sensor's frame (axes aligned with the room's).
std::vector<Eigen::Vector3d> RoomScan(const Eigen::Vector3d& sensor, int num_rays, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(0, 1);
  const Eigen::Vector3d low(-6, -4, -1.5), high(9, 5, 3);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < num_rays; ++i) {
    const Eigen::Vector3d d = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    if (uniform(rng) < 0.1) continue;  // no return
    double t = std::numeric_limits<double>::infinity();
    for (int axis = 0; axis < 3; ++axis) {
      if (d[axis] > 0) t = std::min(t, (high[axis] - sensor[axis]) / d[axis]);
      if (d[axis] < 0) t = std::min(t, (low[axis] - sensor[axis]) / d[axis]);
    }
    points.push_back(t * d + 0.01 * normal(rng) * d);
  }
  return points;
}

TEST(ScanOccupancyGrid, StatesAreThoseOfAPlainReferenceGrid) {
  ScanGridOptions options;
  options.grazing_margin = false;  // the reference has the plain margin
  options.max_range = 8;  // the far walls are out of range
  options.angular_resolution_deg = 1.5;  // 240 x 120 bins, most with returns
  const std::vector<Eigen::Vector3d> scan = RoomScan(Eigen::Vector3d(0.3, -0.2, 0.1), 60000, 3);
  const ScanOccupancyGrid grid(scan, options);
  const ReferenceScanGrid reference(scan, options);
  EXPECT_EQ(grid.NumOccupied(), reference.occupied().size());
  // The centres: one per occupied cell, both accessors alike.
  const std::vector<Eigen::Vector3d> centers = grid.OccupiedCenters();
  ASSERT_EQ(centers.size(), reference.occupied().size());
  size_t i = 0;
  grid.ForEachOccupiedKey([&](const CellKey& key) {
    ASSERT_LT(i, centers.size());
    EXPECT_EQ(CellCenter(key, options.resolution), centers[i++]);
  });
  EXPECT_EQ(i, centers.size());
  std::set<Key3> center_keys;
  for (const Eigen::Vector3d& c : centers) center_keys.insert(reference.KeyOf(c));
  EXPECT_EQ(center_keys, reference.occupied());
  // States at random points through the room and beyond (cell centres on
  // the planes x = +-y included), at the scan points and halfway to them.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> x(-8, 11), y(-6, 7), z(-3, 4.5);
  std::vector<Eigen::Vector3d> queries;
  for (int i = 0; i < 40000; ++i) queries.emplace_back(x(rng), y(rng), z(rng));
  for (size_t i = 0; i < scan.size(); i += 10) {
    queries.push_back(scan[i]);
    queries.push_back(0.5 * scan[i]);
  }
  int counts[3] = {0, 0, 0};  // unknown, free, occupied
  for (const Eigen::Vector3d& q : queries) {
    const CellState expected = reference.StateAt(q);
    ASSERT_EQ(grid.StateAt(q), expected) << q.transpose();
    ++counts[static_cast<int>(expected) + 1];
  }
  EXPECT_GT(counts[0], 10000);
  EXPECT_GT(counts[1], 10000);
  EXPECT_GT(counts[2], 5000);
}

// A spinning LiDAR sees a band of elevations only (the generator's +-15
// degrees, KITTI's -25 to +2): the grid keeps the range image's rows with
// returns and nothing else, and its states stay those of the reference
// everywhere, above and below the band included.
TEST(ScanOccupancyGrid, ABandOfElevationsGivesTheStatesOfTheWholeImage) {
  ScanGridOptions options;
  options.grazing_margin = false;
  options.max_range = 8;
  options.angular_resolution_deg = 1.5;
  for (const auto& [low_deg, high_deg] : {std::pair{-15.0, 15.0}, std::pair{-25.0, 2.0}}) {
    std::vector<Eigen::Vector3d> band;
    for (const Eigen::Vector3d& p : RoomScan(Eigen::Vector3d(0.2, 0.4, -0.1), 120000, 11)) {
      const double elevation_deg = std::asin(p.z() / p.norm()) * 180 / M_PI;
      if (elevation_deg > low_deg && elevation_deg < high_deg) band.push_back(p);
    }
    ASSERT_GT(band.size(), 10000u);
    const ScanOccupancyGrid grid(band, options);
    const ReferenceScanGrid reference(band, options);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> x(-8, 11), y(-6, 7), z(-3, 4.5);
    int counts[3] = {0, 0, 0};  // unknown, free, occupied
    int unknown_outside_band = 0;
    for (int i = 0; i < 40000; ++i) {
      const Eigen::Vector3d q(x(rng), y(rng), z(rng));
      const CellState expected = reference.StateAt(q);
      ASSERT_EQ(grid.StateAt(q), expected) << q.transpose() << " band " << low_deg;
      ++counts[static_cast<int>(expected) + 1];
      const double elevation_deg = std::asin(q.z() / q.norm()) * 180 / M_PI;
      if (elevation_deg > high_deg + 5 || elevation_deg < low_deg - 5) {
        EXPECT_NE(grid.StateAt(q), CellState::kFree) << q.transpose();
        EXPECT_EQ(grid.FreeRangeAt(q), 0.0);
        ++unknown_outside_band;
      }
    }
    EXPECT_GT(counts[1], 1500) << "free cells inside the band";
    EXPECT_GT(unknown_outside_band, 10000);
  }
  // No return at all: every cell unknown.
  const ScanOccupancyGrid empty(std::vector<Eigen::Vector3d>{}, options);
  EXPECT_EQ(empty.StateAt(Eigen::Vector3d(1, 0, 0)), CellState::kUnknown);
  EXPECT_EQ(empty.FreeRangeAt(Eigen::Vector3d(1, 0, 0)), 0.0);
}

// Equation (1) on two room scans, true and wrong motion: the counts of the
// fast path (scan grids read in place) equal a plain loop over the reference
// grids, and a VoxelGrid copy of the source goes the generic way to the same
// counts.
TEST(ConsistencyRatio, ScanGridsGiveTheCountsOfThePlainDefinition) {
  ScanGridOptions options;
  options.grazing_margin = false;  // the reference has the plain margin
  options.max_range = 8;
  options.angular_resolution_deg = 1.5;
  const Eigen::Vector3d sensor_a(0.3, -0.2, 0.1), sensor_b(1.45, 0.6, 0.05);
  const std::vector<Eigen::Vector3d> scan_a = RoomScan(sensor_a, 40000, 8);
  const std::vector<Eigen::Vector3d> scan_b = RoomScan(sensor_b, 40000, 9);
  const ScanOccupancyGrid a(scan_a, options), b(scan_b, options);
  const ReferenceScanGrid reference_b(scan_b, options);
  VoxelGrid voxel_a(options.resolution);
  for (const Eigen::Vector3d& c : a.OccupiedCenters()) {
    voxel_a.Set(voxel_a.KeyOf(c), CellState::kOccupied);
  }
  const Eigen::Isometry3d b_from_a = Pose(0, sensor_a - sensor_b);
  const Eigen::Isometry3d wrong = Pose(0.2, sensor_a - sensor_b + Eigen::Vector3d(0.4, 0, 0));
  for (const Eigen::Isometry3d& motion : {b_from_a, wrong}) {
    ConsistencyRatio expected;
    for (const Eigen::Vector3d& c : a.OccupiedCenters()) {
      const CellState state = reference_b.StateAt(motion * c);
      expected.known += state != CellState::kUnknown ? 1 : 0;
      expected.confirmed += state == CellState::kOccupied ? 1 : 0;
    }
    const ConsistencyRatio fast = ComputeConsistencyRatio(a, b, motion);
    EXPECT_EQ(fast.confirmed, expected.confirmed);
    EXPECT_EQ(fast.known, expected.known);
    EXPECT_DOUBLE_EQ(fast.ratio, static_cast<double>(expected.confirmed) / expected.known);
    const ConsistencyRatio generic = ComputeConsistencyRatio(voxel_a, b, motion);
    EXPECT_EQ(generic.confirmed, expected.confirmed);
    EXPECT_EQ(generic.known, expected.known);
  }
  // Sparse random scans keep r_c low even for the true motion (few cells
  // are hit twice), but the wrong one stays clearly below it.
  EXPECT_GT(ComputeConsistencyRatio(a, b, b_from_a).ratio,
            ComputeConsistencyRatio(a, b, wrong).ratio + 0.1);
}

TEST(ScanOccupancyGrid, FarAndNonFinitePointsAreUnknownAndHugeGridsAreRefused) {
  const ScanOccupancyGrid grid(WallScan(Eigen::Vector3d::Zero()), ScanGridOptions());
  const double inf = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(1e12, 0, 0), Eigen::Vector3d(-3e9, 4e9, 1e300), Eigen::Vector3d(inf, 0, 0),
        Eigen::Vector3d(0, std::nan(""), 0), Eigen::Vector3d(30.25, 0, 0)}) {
    EXPECT_EQ(grid.StateAt(p), CellState::kUnknown) << p.transpose();
  }
  // The scan's non-finite and out-of-range points are left out.
  const ScanOccupancyGrid few({Eigen::Vector3d(inf, 0, 0), Eigen::Vector3d(std::nan(""), 1, 1),
                               Eigen::Vector3d(40, 0, 0), Eigen::Vector3d(2.05, 0.05, 0.05)},
                              ScanGridOptions());
  EXPECT_EQ(few.NumOccupied(), 1u);
  EXPECT_EQ(few.StateAt(Eigen::Vector3d(2.01, 0.01, 0.01)), CellState::kOccupied);
  // A grid whose keys would leave the key set's range is refused up front.
  ScanGridOptions huge;
  huge.max_range = 30;
  huge.resolution = 1e-5;  // 30 m = 3 million cells
  std::string error;
  EXPECT_FALSE(huge.Check(&error));
  EXPECT_NE(error.find("1048575"), std::string::npos) << error;
  EXPECT_THROW(ScanOccupancyGrid({}, huge), std::invalid_argument);
  huge.resolution = 30.0 / 1048000;  // just inside
  EXPECT_TRUE(huge.Check(&error)) << error;
  const ScanOccupancyGrid fine({Eigen::Vector3d(-29.9, 0.5, -0.2)}, huge);
  EXPECT_EQ(fine.StateAt(Eigen::Vector3d(-29.9, 0.5, -0.2)), CellState::kOccupied);
}

// By default the grid reaches as far as one range-image bin spans at most one
// cell: resolution / tan(bin), 11.46 m for 0.1 m cells and 0.5 degree bins
// (22.92 m for 0.2 m cells).
TEST(ScanOccupancyGrid, DefaultRangeIsWhereOneBinSpansOneCell) {
  ScanGridOptions options;
  EXPECT_NEAR(options.EffectiveMaxRange(), 0.1 / std::tan(0.5 * M_PI / 180), 1e-12);
  EXPECT_NEAR(options.EffectiveMaxRange(), 11.4589, 1e-4);
  options.resolution = 0.2;
  EXPECT_NEAR(options.EffectiveMaxRange(), 22.9177, 1e-4);
  options.resolution = 0.1;
  const std::vector<Eigen::Vector3d> scan = {Eigen::Vector3d(11.3, 0.05, 0.05),
                                             Eigen::Vector3d(0.05, 11.7, 0.05)};
  const ScanOccupancyGrid derived(scan, options);
  EXPECT_EQ(derived.NumOccupied(), 1u);
  EXPECT_EQ(derived.StateAt(Eigen::Vector3d(11.3, 0.05, 0.05)), CellState::kOccupied);
  EXPECT_EQ(derived.StateAt(Eigen::Vector3d(0.05, 11.7, 0.05)), CellState::kUnknown);
  // Along the first beam, cells short of the return by more than a cell are free.
  EXPECT_EQ(derived.StateAt(Eigen::Vector3d(6.05, 0.05, 0.05)), CellState::kFree);
  options.max_range = 30;  // a range given is used as it is
  EXPECT_DOUBLE_EQ(options.EffectiveMaxRange(), 30);
  const ScanOccupancyGrid given(scan, options);
  EXPECT_EQ(given.NumOccupied(), 2u);
  EXPECT_EQ(given.StateAt(Eigen::Vector3d(0.05, 11.7, 0.05)), CellState::kOccupied);
  std::string error;
  options.max_range = -1;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_NE(error.find("max_range"), std::string::npos) << error;
  options.max_range = 0.05;  // below the resolution
  EXPECT_FALSE(options.Check(&error));
}

TEST(VoxelGrid, PointsBeyondTheKeyRangeAreUnknownAndHaveNoKey) {
  VoxelGrid grid(0.1);
  const int32_t max = std::numeric_limits<int32_t>::max();
  const int32_t min = std::numeric_limits<int32_t>::min();
  grid.Set(CellKey(max, min, 0), CellState::kOccupied);
  EXPECT_EQ(grid.StateOf(CellKey(max, min, 0)), CellState::kOccupied);
  EXPECT_THROW(grid.KeyOf(Eigen::Vector3d(1e10, 0, 0)), std::out_of_range);
  EXPECT_THROW(grid.KeyOf(Eigen::Vector3d(0, std::nan(""), 0)), std::out_of_range);
  EXPECT_EQ(grid.StateAt(Eigen::Vector3d(1e10, 0, 0)), CellState::kUnknown);
  EXPECT_EQ(grid.StateAt(Eigen::Vector3d(0, 0, -1e300)), CellState::kUnknown);
  // Far but within int32 cells: keys as usual.
  EXPECT_EQ(grid.KeyOf(Eigen::Vector3d(-1e8 - 0.05, 2e8 + 0.05, 0)),
            CellKey(-1000000001, 2000000000, 0));
}

}  // namespace
}  // namespace colmap_lidar

namespace colmap_lidar {
namespace {

// A street seen by a KITTI-like scanner: 64 beams 0.4 degrees apart in
// elevation (+2 to -23.2 degrees), 0.2 degrees in azimuth, 1.73 m above a
// gently rolling road with facades 4-6 m to either side, parked cars and
// poles. On the road the beams land in rings up to half a metre apart
// 10 m out, at grazing angles.
struct StreetBox { Eigen::Vector3d lo, hi; };
struct Street { double ground_z; std::vector<StreetBox> boxes; double amp = 0.04, fx = 1.7, fy = 2.3;
  double Height(double x, double y) const { return ground_z + amp * std::sin(fx * x) * std::cos(fy * y) + 0.02 * x; } };
Street MakeStreet(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  Street s; s.ground_z = -1.73;
  const double left = 4 + 2 * u(rng), right = -(4 + 2 * u(rng));
  // Facades in segments with gaps.
  for (double side : {left, right}) {
    for (double x = -60; x < 60;) {
      const double len = 6 + 14 * u(rng);
      const double depth = side > 0 ? side + 0.5 * u(rng) : side - 0.5 * u(rng);
      StreetBox b; b.lo = Eigen::Vector3d(x, std::min(depth, depth + (side > 0 ? 3 : -3)), s.ground_z);
      b.hi = Eigen::Vector3d(x + len, std::max(depth, depth + (side > 0 ? 3 : -3)), 8 + 6 * u(rng));
      s.boxes.push_back(b);
      x += len + 3 * u(rng);
    }
    // Parked cars along the kerb.
    for (double x = -40; x < 40; x += 5 + 8 * u(rng)) {
      const double y = side > 0 ? side - 1.2 - 1.8 : side + 1.2;
      StreetBox b; b.lo = Eigen::Vector3d(x, y, s.ground_z); b.hi = Eigen::Vector3d(x + 4.2, y + 1.8, s.ground_z + 1.5);
      s.boxes.push_back(b);
    }
    // Poles.
    for (double x = -40; x < 40; x += 8 + 10 * u(rng)) {
      const double y = side > 0 ? side - 0.4 : side + 0.2;
      StreetBox b; b.lo = Eigen::Vector3d(x, y, s.ground_z); b.hi = Eigen::Vector3d(x + 0.2, y + 0.2, s.ground_z + 5);
      s.boxes.push_back(b);
    }
  }
  return s;
}
double Hit(const Street& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
  double best = 1e9;
  if (d.z() < 0) {
    double t = (s.ground_z - o.z()) / d.z();
    for (int it = 0; it < 20 && t > 0; ++it) { const Eigen::Vector3d p = o + t * d; t = (s.Height(p.x(), p.y()) - o.z()) / d.z(); }
    if (t > 0) best = t;
  }
  for (const StreetBox& b : s.boxes) {
    double t0 = 0, t1 = best;
    bool ok = true;
    for (int a = 0; a < 3 && ok; ++a) {
      if (std::abs(d[a]) < 1e-12) { ok = o[a] >= b.lo[a] && o[a] <= b.hi[a]; continue; }
      double ta = (b.lo[a] - o[a]) / d[a], tb = (b.hi[a] - o[a]) / d[a];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta); t1 = std::min(t1, tb);
      ok = t0 <= t1;
    }
    if (ok && t0 > 0 && t0 < best) best = t0;
  }
  return best;
}
// 64 beams 0.4 deg apart from +2 to -23.2 deg, azimuth step 0.2 deg, from a
// sensor at `world_from_sensor`; points in the sensor frame, 80 m at most.
std::vector<Eigen::Vector3d> SparseScan(const Street& s, const Eigen::Isometry3d& world_from_sensor, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 0.01);
  std::uniform_real_distribution<double> u(0, 0.2);
  std::vector<Eigen::Vector3d> points;
  const double phase = u(rng);
  for (int beam = 0; beam < 64; ++beam) {
    const double el = (2.0 - 0.4 * beam) * M_PI / 180;
    for (int k = 0; k < 1800; ++k) {
      const double az = (phase + 0.2 * k) * M_PI / 180;
      const Eigen::Vector3d d_s(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      const Eigen::Vector3d d = world_from_sensor.linear() * d_s;
      const double t = Hit(s, world_from_sensor.translation(), d);
      if (t > 80) continue;
      points.push_back((t + g(rng)) * d_s);
    }
  }
  return points;
}

struct StreetPair {
  std::vector<Eigen::Vector3d> scan_a, scan_b;
  Eigen::Isometry3d b_from_a;
};

// Two scans 1.5 m apart along the street (and a little turned).
StreetPair MakeStreetPair(unsigned seed) {
  const Street street = MakeStreet(seed);
  Eigen::Isometry3d a = Eigen::Isometry3d::Identity(), b = Eigen::Isometry3d::Identity();
  a.translation() = Eigen::Vector3d(0, 0.3 * (seed % 3) - 0.3, 0);
  b.linear() = Eigen::AngleAxisd(0.02 * (seed % 2 ? 1 : -1), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  b.translation() = a.translation() + Eigen::Vector3d(1.5, 0.05, 0);
  return {SparseScan(street, a, seed), SparseScan(street, b, seed + 100), b.inverse() * a};
}

// The grazing margin: the ground between two of scan b's rings, which its
// beams passed just above, is no longer free space that contradicts scan a's
// ground there, so the true motion scores higher both ways; motions 1 m
// sideways (into a facade) or turned by 10 degrees still fail.
TEST(ScanOccupancyGrid, GrazingMarginKeepsRingGapsOfASparseScanUnknown) {
  for (unsigned seed = 1; seed <= 6; ++seed) {
    const StreetPair pair = MakeStreetPair(seed);
    ScanGridOptions paper, margin;
    paper.grazing_margin = false;
    margin.grazing_margin = true;
    const ScanOccupancyGrid a(pair.scan_a, margin), b(pair.scan_b, margin);
    const ScanOccupancyGrid a_paper(pair.scan_a, paper), b_paper(pair.scan_b, paper);
    // Scan a's road cells (within 0.3 m of the road) that scan b calls free.
    size_t road = 0, free_paper = 0, free_now = 0;
    for (const Eigen::Vector3d& c : a.OccupiedCenters()) {
      if (c.z() > -1.73 + 0.3 + 0.02 * std::abs(c.x()) + 0.1) continue;
      ++road;
      free_paper += b_paper.StateAt(pair.b_from_a * c) == CellState::kFree ? 1 : 0;
      free_now += b.StateAt(pair.b_from_a * c) == CellState::kFree ? 1 : 0;
    }
    ASSERT_GT(road, 5000u) << seed;
    EXPECT_GT(static_cast<double>(free_paper) / road, 0.08) << seed;
    EXPECT_LT(static_cast<double>(free_now) / road, 0.5 * free_paper / road) << seed;
    const double ab = ComputeConsistencyRatio(a, b, pair.b_from_a).ratio;
    const double ba = ComputeConsistencyRatio(b, a, pair.b_from_a.inverse()).ratio;
    const double ab_paper = ComputeConsistencyRatio(a_paper, b_paper, pair.b_from_a).ratio;
    const double ba_paper = ComputeConsistencyRatio(b_paper, a_paper, pair.b_from_a.inverse()).ratio;
    EXPECT_GT(std::min(ab, ba), 0.895) << seed << ": " << ab << " / " << ba;
    EXPECT_LT(std::min(ab_paper, ba_paper), 0.895) << seed << ": " << ab_paper << " / " << ba_paper;
    EXPECT_GT(ab, ab_paper + 0.02) << seed;
    EXPECT_GT(ba, ba_paper + 0.02) << seed;
    Eigen::Isometry3d sideways = Eigen::Isometry3d::Identity(), turned = Eigen::Isometry3d::Identity();
    sideways.translation() = Eigen::Vector3d(0, 1, 0);
    turned.linear() = Eigen::AngleAxisd(10 * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    for (const Eigen::Isometry3d& error : {sideways, sideways.inverse(), turned}) {
      const Eigen::Isometry3d wrong = error * pair.b_from_a;
      const double wrong_ab = ComputeConsistencyRatio(a, b, wrong).ratio;
      const double wrong_ba = ComputeConsistencyRatio(b, a, wrong.inverse()).ratio;
      EXPECT_LT(std::max(wrong_ab, wrong_ba), 0.6) << seed << ": " << wrong_ab << " / " << wrong_ba;
    }
  }
}

// The margin per bin: one cell side where the beams meet the surface
// steeply (a facade ahead), resolution / tan(g) on the road at grazing
// angles, growing with the range.
TEST(ScanOccupancyGrid, GrazingMarginFollowsTheIncidenceMeasuredFromTheScan) {
  const StreetPair pair = MakeStreetPair(1);
  ScanGridOptions margin;
  margin.grazing_margin = true;
  const ScanOccupancyGrid grid(pair.scan_a, margin);
  // The margin in a direction: the bin's longest return less the free range.
  auto margin_at = [&pair](const ScanOccupancyGrid& g, const ScanGridOptions& options,
                           const Eigen::Vector3d& direction) {
    const RangeImageBinning binning(options.angular_resolution_deg);
    const int bin = binning.BinOf(direction);
    double longest = 0;
    for (const Eigen::Vector3d& p : pair.scan_a) {
      if (p.norm() <= options.EffectiveMaxRange() && binning.BinOf(p) == bin) {
        longest = std::max(longest, static_cast<double>(static_cast<float>(p.norm())));
      }
    }
    EXPECT_GT(longest, 0) << "no return towards " << direction.transpose();
    return longest - g.FreeRangeAt(direction);
  };
  // Road 5 m and 10 m ahead: elevations atan(1.73 / r) below the horizon.
  const double near_margin = margin_at(grid, margin, Eigen::Vector3d(5, 0.05, -1.73));
  const double far_margin = margin_at(grid, margin, Eigen::Vector3d(10, 0.05, -1.73));
  EXPECT_GT(near_margin, 0.2);
  EXPECT_GT(far_margin, 0.45);
  EXPECT_GT(far_margin, 1.5 * near_margin);
  // A facade straight to the side, at about sensor height: steep incidence.
  EXPECT_NEAR(margin_at(grid, margin, Eigen::Vector3d(0.05, 4.5, 0.05)), 0.1, 0.02);
  // The paper's rule: one cell side, to within the free range's step.
  ScanGridOptions paper;
  paper.grazing_margin = false;
  const ScanOccupancyGrid paper_grid(pair.scan_a, paper);
  const double paper_margin = margin_at(paper_grid, paper, Eigen::Vector3d(10, 0.05, -1.73));
  EXPECT_GE(paper_margin, 0.1 - 1e-9);
  EXPECT_LE(paper_margin, 0.1 + paper_grid.FreeRangeStep());
}

}  // namespace
}  // namespace colmap_lidar
