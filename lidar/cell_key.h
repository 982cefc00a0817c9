// The one voxel key of the project: the cube of side `side` (metres) that
// holds a point, floor(point / side) per coordinate, as three int32. Used
// by the occupancy grids, the scans' thinning into key points and the
// merged cloud's voxel filter.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>

#include <Eigen/Core>

namespace colmap_lidar {

using CellKey = Eigen::Matrix<int32_t, 3, 1>;

// The key of `point`, or nullopt where a coordinate's index does not fit in
// int32 or the point is not finite (never a key that wrapped around).
std::optional<CellKey> CellKeyOf(const Eigen::Vector3d& point, double side);

// The same without the range check, for points the caller has bounded.
inline CellKey CellKeyOfBounded(const Eigen::Vector3d& point, double side) {
  return (point / side).array().floor().cast<int32_t>().matrix();
}

// The centre of the cell.
inline Eigen::Vector3d CellCenter(const CellKey& key, double side) {
  return (key.cast<double>() + Eigen::Vector3d::Constant(0.5)) * side;
}

// For unordered containers (Teschner et al.'s spatial hash).
struct CellKeyHash {
  size_t operator()(const CellKey& k) const {
    return static_cast<size_t>((static_cast<uint64_t>(static_cast<uint32_t>(k.x())) * 73856093u) ^
                               (static_cast<uint64_t>(static_cast<uint32_t>(k.y())) * 19349669u) ^
                               (static_cast<uint64_t>(static_cast<uint32_t>(k.z())) * 83492791u));
  }
};

// Lexicographic order: x, then y, then z.
struct CellKeyLess {
  bool operator()(const CellKey& a, const CellKey& b) const {
    return std::array<int32_t, 3>{a.x(), a.y(), a.z()} < std::array<int32_t, 3>{b.x(), b.y(), b.z()};
  }
};

}  // namespace colmap_lidar
