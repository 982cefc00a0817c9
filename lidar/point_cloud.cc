#include "lidar/point_cloud.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <stdexcept>

namespace colmap_lidar {

PointCloud ReadKittiScan(const std::string& path, ScanReadStats* stats) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw std::runtime_error(path + ": cannot open KITTI scan");
  const std::streamoff bytes = in.tellg();
  constexpr std::streamoff kRecordBytes = 4 * sizeof(float);
  if (bytes % kRecordBytes != 0) {
    throw std::runtime_error(path + ": KITTI scan is truncated or corrupt: " +
                             std::to_string(bytes) + " bytes is not a multiple of " +
                             std::to_string(kRecordBytes) + " (x, y, z, intensity)");
  }
  const size_t num_records = static_cast<size_t>(bytes / kRecordBytes);
  std::vector<float> data(4 * num_records);
  in.seekg(0);
  if (!in.read(reinterpret_cast<char*>(data.data()), bytes)) {
    throw std::runtime_error(path + ": cannot read " + std::to_string(bytes) + " bytes");
  }
  PointCloud cloud;
  cloud.points.reserve(num_records);
  cloud.intensities.reserve(num_records);
  for (size_t i = 0; i < num_records; ++i) {
    cloud.points.emplace_back(data[4 * i], data[4 * i + 1], data[4 * i + 2]);
    cloud.intensities.push_back(data[4 * i + 3]);
  }
  const size_t dropped = RemoveNonFinitePoints(&cloud);
  if (stats) {
    stats->num_records = num_records;
    stats->num_non_finite = dropped;
  }
  return cloud;
}

size_t RemoveNonFinitePoints(PointCloud* cloud) {
  const bool has_intensity = cloud->intensities.size() == cloud->points.size();
  const bool has_colors = cloud->has_colors();
  size_t kept = 0;
  for (size_t i = 0; i < cloud->points.size(); ++i) {
    if (!cloud->points[i].allFinite()) continue;
    cloud->points[kept] = cloud->points[i];
    if (has_intensity) cloud->intensities[kept] = cloud->intensities[i];
    if (has_colors) {
      cloud->colors[kept] = cloud->colors[i];
      cloud->seen[kept] = cloud->seen[i];
    }
    ++kept;
  }
  const size_t removed = cloud->points.size() - kept;
  cloud->points.resize(kept);
  if (has_intensity) cloud->intensities.resize(kept);
  if (has_colors) {
    cloud->colors.resize(kept);
    cloud->seen.resize(kept);
  }
  return removed;
}

PointCloud TransformPointCloud(const PointCloud& cloud,
                               const Eigen::Isometry3d& target_from_source) {
  PointCloud out;
  out.intensities = cloud.intensities;
  out.colors = cloud.colors;
  out.seen = cloud.seen;
  out.points.reserve(cloud.points.size());
  for (const Eigen::Vector3d& p : cloud.points) out.points.push_back(target_from_source * p);
  return out;
}

}  // namespace colmap_lidar
