// The plain OctoMap build of a scan's occupancy grid (insertPointCloud with
// ray casting from the sensor), behind the project's grid interface: the
// reference the fast ScanOccupancyGrid is checked against, and the paper's
// own implementation. OctoMap stays inside this adapter.
#pragma once

#include <memory>
#include <vector>

#include "lidar/occupancy_grid.h"

namespace octomap {
class OcTree;
}

namespace colmap_lidar {

class OctomapGrid : public OccupancyGrid {
 public:
  // Points in the scan's frame (sensor at the origin); points farther than
  // max_range are cut there, as OctoMap does.
  OctomapGrid(const std::vector<Eigen::Vector3d>& points_in_scan, double resolution,
              double max_range);
  ~OctomapGrid() override;
  CellState StateAt(const Eigen::Vector3d& point) const override;
  std::vector<Eigen::Vector3d> OccupiedCenters() const override;

 private:
  std::unique_ptr<octomap::OcTree> tree_;
};

}  // namespace colmap_lidar
