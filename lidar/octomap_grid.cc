#include "lidar/octomap_grid.h"

#include <octomap/OcTree.h>

namespace colmap_lidar {

OctomapGrid::OctomapGrid(const std::vector<Eigen::Vector3d>& points_in_scan, double resolution,
                         double max_range)
    : tree_(std::make_unique<octomap::OcTree>(resolution)) {
  octomap::Pointcloud cloud;
  for (const Eigen::Vector3d& p : points_in_scan) {
    cloud.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()),
                    static_cast<float>(p.z()));
  }
  tree_->insertPointCloud(cloud, octomap::point3d(0, 0, 0), max_range);
  tree_->expand();  // every leaf at the finest resolution
}

OctomapGrid::~OctomapGrid() = default;

CellState OctomapGrid::StateAt(const Eigen::Vector3d& point) const {
  const octomap::OcTreeNode* node = tree_->search(point.x(), point.y(), point.z());
  if (node == nullptr) return CellState::kUnknown;
  return tree_->isNodeOccupied(node) ? CellState::kOccupied : CellState::kFree;
}

std::vector<Eigen::Vector3d> OctomapGrid::OccupiedCenters() const {
  std::vector<Eigen::Vector3d> centers;
  for (auto it = tree_->begin_leafs(), end = tree_->end_leafs(); it != end; ++it) {
    if (tree_->isNodeOccupied(*it)) {
      centers.emplace_back(it.getX(), it.getY(), it.getZ());
    }
  }
  return centers;
}

}  // namespace colmap_lidar
