// Occupancy grids and the consistency ratio of two of them (paper,
// "Relative Motion Validation", equation (1)).
//
// A grid divides space into cubes of side `resolution` (metres); cell
// (i, j, k) covers [i r, (i + 1) r) x [j r, (j + 1) r) x [k r, (k + 1) r)
// and has centre ((i + 1/2) r, ...). Each cell is occupied (1), free (0) or
// unknown (-1); cells never set are unknown.
#pragma once

#include <cstdint>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace colmap_lidar {

enum class CellState : int8_t { kUnknown = -1, kFree = 0, kOccupied = 1 };

using CellKey = Eigen::Matrix<int32_t, 3, 1>;

class VoxelGrid {
 public:
  // Throws std::invalid_argument unless resolution > 0.
  explicit VoxelGrid(double resolution);

  double resolution() const { return resolution_; }
  CellKey KeyOf(const Eigen::Vector3d& point) const;
  Eigen::Vector3d CenterOf(const CellKey& key) const;

  void Set(const CellKey& key, CellState state);
  CellState StateOf(const CellKey& key) const;
  CellState StateAt(const Eigen::Vector3d& point) const { return StateOf(KeyOf(point)); }

  // Centres of the occupied cells (in no particular order).
  std::vector<Eigen::Vector3d> OccupiedCenters() const;
  size_t NumCells(CellState state) const;

 private:
  struct KeyHash {
    size_t operator()(const CellKey& k) const;
  };
  double resolution_;
  std::unordered_map<CellKey, CellState, KeyHash> cells_;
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
ConsistencyRatio ComputeConsistencyRatio(const VoxelGrid& source, const VoxelGrid& target,
                                         const Eigen::Isometry3d& target_from_source);

}  // namespace colmap_lidar
