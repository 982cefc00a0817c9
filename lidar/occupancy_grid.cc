#include "lidar/occupancy_grid.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace colmap_lidar {

VoxelGrid::VoxelGrid(double resolution) : resolution_(resolution) {
  if (!(resolution > 0) || !std::isfinite(resolution)) {
    throw std::invalid_argument("grid resolution must be positive, got " +
                                std::to_string(resolution));
  }
}

size_t VoxelGrid::KeyHash::operator()(const CellKey& k) const {
  // Three large primes (Teschner et al.'s spatial hash).
  return static_cast<size_t>((static_cast<uint64_t>(static_cast<uint32_t>(k.x())) * 73856093u) ^
                             (static_cast<uint64_t>(static_cast<uint32_t>(k.y())) * 19349669u) ^
                             (static_cast<uint64_t>(static_cast<uint32_t>(k.z())) * 83492791u));
}

CellKey VoxelGrid::KeyOf(const Eigen::Vector3d& point) const {
  return CellKey(static_cast<int32_t>(std::floor(point.x() / resolution_)),
                 static_cast<int32_t>(std::floor(point.y() / resolution_)),
                 static_cast<int32_t>(std::floor(point.z() / resolution_)));
}

Eigen::Vector3d VoxelGrid::CenterOf(const CellKey& key) const {
  return (key.cast<double>() + Eigen::Vector3d::Constant(0.5)) * resolution_;
}

void VoxelGrid::Set(const CellKey& key, CellState state) {
  if (state == CellState::kUnknown) {
    cells_.erase(key);
  } else {
    cells_[key] = state;
  }
}

CellState VoxelGrid::StateOf(const CellKey& key) const {
  const auto it = cells_.find(key);
  return it == cells_.end() ? CellState::kUnknown : it->second;
}

std::vector<Eigen::Vector3d> VoxelGrid::OccupiedCenters() const {
  std::vector<Eigen::Vector3d> centers;
  for (const auto& [key, state] : cells_) {
    if (state == CellState::kOccupied) centers.push_back(CenterOf(key));
  }
  return centers;
}

size_t VoxelGrid::NumCells(CellState state) const {
  if (state == CellState::kUnknown) {
    throw std::invalid_argument("unknown cells are not stored; they are all the others");
  }
  size_t n = 0;
  for (const auto& [key, s] : cells_) n += s == state ? 1 : 0;
  return n;
}

ConsistencyRatio ComputeConsistencyRatio(const VoxelGrid& source, const VoxelGrid& target,
                                         const Eigen::Isometry3d& target_from_source) {
  ConsistencyRatio r;
  for (const Eigen::Vector3d& center : source.OccupiedCenters()) {
    const CellState state = target.StateAt(target_from_source * center);
    if (state == CellState::kUnknown) continue;
    ++r.known;
    if (state == CellState::kOccupied) ++r.confirmed;
  }
  r.ratio = r.known == 0 ? 0.0 : static_cast<double>(r.confirmed) / static_cast<double>(r.known);
  return r;
}

}  // namespace colmap_lidar
