// LiDAR scans as plain Eigen containers. The LiDAR core needs nothing of
// COLMAP's formats: poses are Eigen::Isometry3d, named target_from_source.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace colmap_lidar {

using Rgb = Eigen::Matrix<uint8_t, 3, 1>;

struct PointCloud {
  std::vector<Eigen::Vector3d> points;  // metres, in the frame of the scan
  std::vector<float> intensities;       // empty or one per point
  // Empty or one per point each: the colour (red, green, blue) and whether
  // an image gave it (1), or no image sees the point (0: its colour is its
  // intensity as grey, or mid grey).
  std::vector<Rgb> colors;
  std::vector<uint8_t> seen;
  size_t size() const { return points.size(); }
  bool has_colors() const { return colors.size() == points.size() && seen.size() == points.size(); }
};

struct ScanReadStats {
  size_t num_records = 0;     // points in the file
  size_t num_non_finite = 0;  // dropped: a NaN or Inf coordinate
};

// KITTI Velodyne scan: float32 x, y, z, intensity per point, little-endian.
// Non-finite points are dropped and counted. Throws std::runtime_error naming
// the file if it cannot be read or its size is not a multiple of 16 bytes.
PointCloud ReadKittiScan(const std::string& path, ScanReadStats* stats = nullptr);

// Removes points with a NaN or Inf coordinate (and their intensities);
// returns how many were removed.
size_t RemoveNonFinitePoints(PointCloud* cloud);

// target_from_source applied to every point.
PointCloud TransformPointCloud(const PointCloud& cloud,
                               const Eigen::Isometry3d& target_from_source);

}  // namespace colmap_lidar
