#include "lidar/occupancy_grid.h"

#include <algorithm>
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

bool ScanGridOptions::Check(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!(resolution > 0)) return fail("grid resolution must be positive");
  if (!(max_range > resolution)) return fail("grid max_range must exceed the resolution");
  if (!(angular_resolution_deg > 0 && angular_resolution_deg <= 10)) {
    return fail("grid angular_resolution_deg must be in (0, 10]");
  }
  return true;
}

ScanOccupancyGrid::ScanOccupancyGrid(const std::vector<Eigen::Vector3d>& points_in_scan,
                                     const ScanGridOptions& options)
    : options_(options), occupied_(options.resolution > 0 ? options.resolution : 1.0) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  num_azimuth_bins_ = static_cast<int>(std::ceil(360.0 / options.angular_resolution_deg));
  num_elevation_bins_ = static_cast<int>(std::ceil(180.0 / options.angular_resolution_deg));
  max_range_.assign(static_cast<size_t>(num_azimuth_bins_) * num_elevation_bins_, 0.f);
  for (const Eigen::Vector3d& p : points_in_scan) {
    const double range = p.norm();
    if (!std::isfinite(range) || range > options.max_range || range < 1e-6) continue;
    occupied_.Set(occupied_.KeyOf(p), CellState::kOccupied);
    float& bin = max_range_[static_cast<size_t>(BinOf(p / range))];
    bin = std::max(bin, static_cast<float>(range));
  }
}

int ScanOccupancyGrid::BinOf(const Eigen::Vector3d& direction) const {
  const double azimuth = std::atan2(direction.y(), direction.x()) + M_PI;          // [0, 2 pi]
  const double elevation = std::asin(std::clamp(direction.z(), -1.0, 1.0)) + M_PI / 2;  // [0, pi]
  const int a = std::min(num_azimuth_bins_ - 1,
                         static_cast<int>(azimuth / (2 * M_PI) * num_azimuth_bins_));
  const int e = std::min(num_elevation_bins_ - 1,
                         static_cast<int>(elevation / M_PI * num_elevation_bins_));
  return e * num_azimuth_bins_ + a;
}

CellState ScanOccupancyGrid::StateAt(const Eigen::Vector3d& point) const {
  const CellKey key = occupied_.KeyOf(point);
  if (occupied_.StateOf(key) == CellState::kOccupied) return CellState::kOccupied;
  const Eigen::Vector3d center = occupied_.CenterOf(key);
  const double distance = center.norm();
  if (distance > options_.max_range || distance < 1e-6) return CellState::kUnknown;
  // Free if a beam in this direction went on beyond the whole cell.
  const float measured = max_range_[static_cast<size_t>(BinOf(center / distance))];
  return measured > distance + options_.resolution ? CellState::kFree : CellState::kUnknown;
}

ConsistencyRatio ComputeConsistencyRatio(const OccupancyGrid& source, const OccupancyGrid& target,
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
