// The residual functors of the adjustments, in one file (Ceres automatic
// differentiation; poses as Eigen quaternions (x, y, z, w) and translations):
//   ReprojectionError            a point through a rig pose (a parameter) and
//                                a fixed camera of the rig: the relative
//                                motions' refinement (stereo_rig) and the
//                                joint bundle adjustment (sfm);
//   RightCameraReprojectionError the same with the right camera's rotation a
//                                parameter (it turns about its own centre);
//   LidarPointToPlaneError       a key point of one scan on a plane of
//                                another (the paper's LiDAR residual);
//   JointPointToPlaneError       a visual point on a scan's plane (the
//                                paper's joint residual).
// Each residual is divided by its sigma: camera ones in pixels over pixels,
// the LiDAR and joint ones in metres over metres.
#pragma once

#include <ceres/ceres.h>
#include <Eigen/Core>
#include <Eigen/Geometry>

#include "base/rigid3.h"

namespace colmap_lidar {

template <typename T>
using Vector3 = Eigen::Matrix<T, 3, 1>;

// b_from_a * x, with b_from_a given as (q, t).
template <typename T>
Vector3<T> Apply(const T* q, const T* t, const Vector3<T>& x) {
  const Eigen::Map<const Eigen::Quaternion<T>> rotation(q);
  const Eigen::Map<const Vector3<T>> translation(t);
  return rotation * x + translation;
}

// b_from_a^-1 * x.
template <typename T>
Vector3<T> ApplyInverse(const T* q, const T* t, const Vector3<T>& x) {
  const Eigen::Map<const Eigen::Quaternion<T>> rotation(q);
  const Eigen::Map<const Vector3<T>> translation(t);
  return rotation.conjugate() * (x - translation);
}

// A point in a camera's frame against its observation in normalised image
// coordinates: scale * (pi(p) - xy), pi(p) = (p_x / p_z, p_y / p_z).
template <typename T>
void NormalisedImageResidual(const Vector3<T>& in_cam, const Eigen::Vector2d& xy, double scale,
                             T* residual) {
  residual[0] = T(scale) * (in_cam[0] / in_cam[2] - T(xy.x()));
  residual[1] = T(scale) * (in_cam[1] / in_cam[2] - T(xy.y()));
}

// A point X of the world (for a relative motion: station i's left camera
// frame) through rig_from_world (q, t) and the fixed cam_from_rig, against
// its undistorted normalised observation xy: focal / sigma * (pi(R_c (q X +
// t) + t_c) - xy), pixels over sigma. Parameters: rig rotation (4), rig
// translation (3), point (3). A point seen from the rig frame itself takes
// the identity as a constant rig pose.
struct ReprojectionError {
  ReprojectionError(const Rigid3d& cam_from_rig, const Eigen::Vector2d& xy, double focal,
                    double sigma)
      : cam_rotation(cam_from_rig.rotation.normalized().toRotationMatrix()),
        cam_translation(cam_from_rig.translation),
        xy(xy),
        scale(focal / sigma) {}

  template <typename T>
  bool operator()(const T* rig_q, const T* rig_t, const T* point, T* residual) const {
    const Vector3<T> in_rig = Apply(rig_q, rig_t, Vector3<T>(point[0], point[1], point[2]));
    const Vector3<T> in_cam = cam_rotation.cast<T>() * in_rig + cam_translation.cast<T>();
    NormalisedImageResidual(in_cam, xy, scale, residual);
    return true;
  }

  static ceres::CostFunction* Create(const Rigid3d& cam_from_rig, const Eigen::Vector2d& xy,
                                     double focal, double sigma) {
    return new ceres::AutoDiffCostFunction<ReprojectionError, 2, 4, 3, 3>(
        new ReprojectionError(cam_from_rig, xy, focal, sigma));
  }

  Eigen::Matrix3d cam_rotation;
  Eigen::Vector3d cam_translation;
  Eigen::Vector2d xy;
  double scale;
};

// Reprojection into the right camera with its rotation a parameter: the
// camera turns in place about its centre in the rig (the baseline held),
// right = rotation * (rig - centre); pixels over sigma. Parameters: rig
// rotation, rig translation, point, right_from_rig rotation (4).
struct RightCameraReprojectionError {
  RightCameraReprojectionError(const Eigen::Vector3d& right_center_in_rig,
                               const Eigen::Vector2d& xy, double focal, double sigma)
      : right_center_in_rig(right_center_in_rig), xy(xy), scale(focal / sigma) {}

  template <typename T>
  bool operator()(const T* rig_q, const T* rig_t, const T* point, const T* right_q,
                  T* residual) const {
    const Vector3<T> in_rig = Apply(rig_q, rig_t, Vector3<T>(point[0], point[1], point[2]));
    const Eigen::Map<const Eigen::Quaternion<T>> right_from_rig(right_q);
    const Vector3<T> in_cam = right_from_rig * (in_rig - right_center_in_rig.cast<T>());
    NormalisedImageResidual(in_cam, xy, scale, residual);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& right_center_in_rig,
                                     const Eigen::Vector2d& xy, double focal, double sigma) {
    return new ceres::AutoDiffCostFunction<RightCameraReprojectionError, 2, 4, 3, 3, 4>(
        new RightCameraReprojectionError(right_center_in_rig, xy, focal, sigma));
  }

  Eigen::Vector3d right_center_in_rig;
  Eigen::Vector2d xy;
  double scale;
};

// A key point of scan a mapped into scan b (world_from_lidar_a, then
// lidar_b_from_world); its signed distance to b's plane (centre, unit
// normal), over sigma. Parameters: rig_a_from_world (4, 3), rig_b_from_world
// (4, 3), lidar_from_rig (4, 3).
struct LidarPointToPlaneError {
  LidarPointToPlaneError(const Eigen::Vector3d& point_in_lidar_a,
                         const Eigen::Vector3d& plane_center_in_lidar_b,
                         const Eigen::Vector3d& plane_normal_in_lidar_b, double sigma)
      : point_in_lidar_a(point_in_lidar_a),
        center(plane_center_in_lidar_b),
        normal(plane_normal_in_lidar_b),
        inv_sigma(1.0 / sigma) {}

  template <typename T>
  bool operator()(const T* rig_a_q, const T* rig_a_t, const T* rig_b_q, const T* rig_b_t,
                  const T* lidar_q, const T* lidar_t, T* residual) const {
    const Vector3<T> in_rig_a = ApplyInverse(lidar_q, lidar_t, point_in_lidar_a.cast<T>().eval());
    const Vector3<T> in_world = ApplyInverse(rig_a_q, rig_a_t, in_rig_a);
    const Vector3<T> in_lidar_b = Apply(lidar_q, lidar_t, Apply(rig_b_q, rig_b_t, in_world));
    residual[0] = T(inv_sigma) * normal.cast<T>().dot(in_lidar_b - center.cast<T>());
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& point_in_lidar_a,
                                     const Eigen::Vector3d& plane_center_in_lidar_b,
                                     const Eigen::Vector3d& plane_normal_in_lidar_b,
                                     double sigma) {
    return new ceres::AutoDiffCostFunction<LidarPointToPlaneError, 1, 4, 3, 4, 3, 4, 3>(
        new LidarPointToPlaneError(point_in_lidar_a, plane_center_in_lidar_b,
                                   plane_normal_in_lidar_b, sigma));
  }

  Eigen::Vector3d point_in_lidar_a, center, normal;
  double inv_sigma;
};

// A visual point mapped into a station's scan frame; its signed distance to
// the scan's plane there, over sigma. Parameters: point (3),
// rig_from_world (4, 3), lidar_from_rig (4, 3).
struct JointPointToPlaneError {
  JointPointToPlaneError(const Eigen::Vector3d& plane_center_in_lidar,
                         const Eigen::Vector3d& plane_normal_in_lidar, double sigma)
      : center(plane_center_in_lidar), normal(plane_normal_in_lidar), inv_sigma(1.0 / sigma) {}

  template <typename T>
  bool operator()(const T* point, const T* rig_q, const T* rig_t, const T* lidar_q,
                  const T* lidar_t, T* residual) const {
    const Vector3<T> in_lidar = Apply(
        lidar_q, lidar_t, Apply(rig_q, rig_t, Vector3<T>(point[0], point[1], point[2])));
    residual[0] = T(inv_sigma) * normal.cast<T>().dot(in_lidar - center.cast<T>());
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& plane_center_in_lidar,
                                     const Eigen::Vector3d& plane_normal_in_lidar, double sigma) {
    return new ceres::AutoDiffCostFunction<JointPointToPlaneError, 1, 3, 4, 3, 4, 3>(
        new JointPointToPlaneError(plane_center_in_lidar, plane_normal_in_lidar, sigma));
  }

  Eigen::Vector3d center, normal;
  double inv_sigma;
};

}  // namespace colmap_lidar
