#include "lidar/cell_key.h"

#include <limits>

#include <Eigen/Dense>

namespace colmap_lidar {

std::optional<CellKey> CellKeyOf(const Eigen::Vector3d& point, double side) {
  const Eigen::Array3d index = (point / side).array().floor();
  // NaN fails both comparisons.
  if (!((index >= static_cast<double>(std::numeric_limits<int32_t>::min())).all() &&
        (index <= static_cast<double>(std::numeric_limits<int32_t>::max())).all())) {
    return std::nullopt;
  }
  return index.cast<int32_t>().matrix();
}

}  // namespace colmap_lidar
