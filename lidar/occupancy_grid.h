// Occupancy grids and the consistency ratio of two of them (paper,
// "Relative Motion Validation", equation (1)).
//
// A grid divides space into cubes of side `resolution` (metres); cell
// (i, j, k) covers [i r, (i + 1) r) x [j r, (j + 1) r) x [k r, (k + 1) r)
// and has centre ((i + 1/2) r, ...). Each cell is occupied (1), free (0) or
// unknown (-1); cells never set are unknown.
#pragma once

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace colmap_lidar {

enum class CellState : int8_t { kUnknown = -1, kFree = 0, kOccupied = 1 };

using CellKey = Eigen::Matrix<int32_t, 3, 1>;

// What the consistency ratio needs of a grid.
class OccupancyGrid {
 public:
  virtual ~OccupancyGrid() = default;
  virtual CellState StateAt(const Eigen::Vector3d& point) const = 0;
  // Centres of the occupied cells (in no particular order).
  virtual std::vector<Eigen::Vector3d> OccupiedCenters() const = 0;
};

// Cells set one by one (hand-made grids, tests).
class VoxelGrid : public OccupancyGrid {
 public:
  // Throws std::invalid_argument unless resolution > 0.
  explicit VoxelGrid(double resolution);

  double resolution() const { return resolution_; }
  CellKey KeyOf(const Eigen::Vector3d& point) const;
  Eigen::Vector3d CenterOf(const CellKey& key) const;

  void Set(const CellKey& key, CellState state);
  CellState StateOf(const CellKey& key) const;
  CellState StateAt(const Eigen::Vector3d& point) const override {
    return StateOf(KeyOf(point));
  }
  std::vector<Eigen::Vector3d> OccupiedCenters() const override;
  size_t NumCells(CellState state) const;

 private:
  struct KeyHash {
    size_t operator()(const CellKey& k) const;
  };
  double resolution_;
  std::unordered_map<CellKey, CellState, KeyHash> cells_;
};

// The grid of one scan, in the scan's frame with the sensor at the origin:
// a cell is occupied if a point falls in it; free if it lies along a
// measured beam, i.e. the scan measured a longer range in the cell centre's
// direction (a spherical range image of the scan, bins of about the angle a
// cell subtends at max_range, stands in for casting every ray); unknown
// otherwise (behind surfaces, beyond max_range, directions with no return).
struct ScanGridOptions {
  double resolution = 0.1;          // metres, cell side
  double max_range = 30.0;          // metres; farther points are ignored
  double angular_resolution_deg = 0.5;  // range-image bin, degrees
  bool Check(std::string* error) const;
};

class ScanOccupancyGrid : public OccupancyGrid {
 public:
  // Throws std::invalid_argument for bad options.
  ScanOccupancyGrid(const std::vector<Eigen::Vector3d>& points_in_scan,
                    const ScanGridOptions& options);
  CellState StateAt(const Eigen::Vector3d& point) const override;
  std::vector<Eigen::Vector3d> OccupiedCenters() const override {
    return occupied_.OccupiedCenters();
  }
  size_t NumOccupied() const { return occupied_.NumCells(CellState::kOccupied); }

 private:
  int BinOf(const Eigen::Vector3d& direction) const;
  ScanGridOptions options_;
  VoxelGrid occupied_;
  int num_azimuth_bins_ = 0, num_elevation_bins_ = 0;
  std::vector<float> max_range_;  // per bin; 0 where nothing returned
};

struct ConsistencyRatio {
  double ratio = 0;        // confirmed / known; 0 when known == 0
  size_t confirmed = 0;    // source occupied cells landing on target occupied cells
  size_t known = 0;        // ... landing on target cells that are not unknown
};

// Equation (1): over the occupied cells c of `source`,
//   r_c = sum I(G_t(R c + t) = 1) / sum I(G_t(R c + t) != -1),
// with (R, t) = target_from_source. Unknown target cells count in neither
// sum.
ConsistencyRatio ComputeConsistencyRatio(const OccupancyGrid& source, const OccupancyGrid& target,
                                         const Eigen::Isometry3d& target_from_source);

}  // namespace colmap_lidar
