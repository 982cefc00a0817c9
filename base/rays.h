// Viewing rays and the one triangulator of the project: the least-squares
// intersection of two or more rays (the relative motions' stereo and
// 3-/4-view points, the RANSAC triangulation's two-view hypotheses).
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "base/rigid3.h"

namespace colmap_lidar {

// A viewing ray in a common frame; `direction` is a unit vector.
struct Ray {
  Eigen::Vector3d center;
  Eigen::Vector3d direction;
};

// The ray of a unit bearing (in the camera's frame) of a camera at
// cam_from_frame, in the frame.
Ray RayOf(const Rigid3d& cam_from_frame, const Eigen::Vector3d& bearing);

// The angle between two vectors, degrees.
double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

// The largest angle between two of the lines from the centres to the point,
// degrees (0 for fewer than two centres): the point's triangulation angle.
double LargestAngleAtPointDeg(const Eigen::Vector3d& point,
                              const std::vector<Eigen::Vector3d>& centers);

// Least-squares intersection of the rays: argmin_X sum_r |(I - d d^T)(X - c)|^2
// (for two rays the midpoint of their common perpendicular). Nullopt if the
// point is not in front of every ray or the largest angle between two rays
// at the point is below min_angle_deg (or zero).
std::optional<Eigen::Vector3d> TriangulateRays(const std::vector<Ray>& rays,
                                               double min_angle_deg);

}  // namespace colmap_lidar
