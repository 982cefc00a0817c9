#include "base/rays.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>

namespace colmap_lidar {

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

Ray RayOf(const Rigid3d& cam_from_frame, const Eigen::Vector3d& bearing) {
  const Rigid3d frame_from_cam = cam_from_frame.Inverse();
  return {frame_from_cam.translation, frame_from_cam.rotation * bearing};
}

double LargestAngleAtPointDeg(const Eigen::Vector3d& point,
                              const std::vector<Eigen::Vector3d>& centers) {
  double largest = 0;
  for (size_t a = 0; a < centers.size(); ++a) {
    for (size_t b = a + 1; b < centers.size(); ++b) {
      largest = std::max(largest, AngleDeg(point - centers[a], point - centers[b]));
    }
  }
  return largest;
}

// Least-squares intersection of the rays: argmin_X sum_r |(I - d d^T)(X - c)|^2
// (for two rays the midpoint of their common perpendicular). Nullopt if the
// point is not in front of every ray or the largest angle between two rays
// at the point is below min_angle_deg (or zero).
std::optional<Eigen::Vector3d> TriangulateRays(const std::vector<Ray>& rays,
                                               double min_angle_deg) {
  Eigen::Matrix3d lhs = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (const Ray& ray : rays) {
    const Eigen::Matrix3d projector =
        Eigen::Matrix3d::Identity() - ray.direction * ray.direction.transpose();
    lhs += projector;
    rhs += projector * ray.center;
  }
  const Eigen::Vector3d point = lhs.ldlt().solve(rhs);
  if (!point.allFinite()) return std::nullopt;
  std::vector<Eigen::Vector3d> centers;
  centers.reserve(rays.size());
  for (const Ray& ray : rays) {
    if (!((point - ray.center).dot(ray.direction) > 0)) return std::nullopt;
    centers.push_back(ray.center);
  }
  const double max_angle_deg = LargestAngleAtPointDeg(point, centers);
  if (!(max_angle_deg > 0) || max_angle_deg < min_angle_deg) {
    return std::nullopt;
  }
  return point;
}

}  // namespace colmap_lidar
