// The residual functors of the adjustments, in one file (poses as Eigen
// quaternions (x, y, z, w) and translations):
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
//
// Each functor's Create() gives its Ceres automatic differentiation (the
// relative motions' refinement uses it, and it is the reference the tests
// hold the analytic versions to). Each also has an analytic cost function
// with the same residual and the same parameter blocks, the one the joint
// bundle adjustment uses: ReprojectionCost, RightCameraReprojectionCost,
// LidarPointToPlaneCost, JointPointToPlaneCost. Their Jacobians are with
// respect to the 4 ambient quaternion coefficients, in Eigen's (x, y, z, w)
// order, and the 3 coordinates of a translation or point (the quaternion
// manifold maps them to the tangent space), and they are those of the
// formulas as written, for a non-unit quaternion too (see
// QuaternionTimesPointJacobianWrtCoeffs).
#pragma once

#include <algorithm>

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

// ReprojectionError for the camera whose frame is the rig's (the left
// camera of a station): cam_from_rig is the identity and is not stored,
// which halves the residual's size in a bundle of millions of them.
// Parameters: rig rotation (4), rig translation (3), point (3).
struct RigCameraReprojectionError {
  RigCameraReprojectionError(const Eigen::Vector2d& xy, double focal, double sigma)
      : xy(xy), scale(focal / sigma) {}

  template <typename T>
  bool operator()(const T* rig_q, const T* rig_t, const T* point, T* residual) const {
    const Vector3<T> in_cam = Apply(rig_q, rig_t, Vector3<T>(point[0], point[1], point[2]));
    NormalisedImageResidual(in_cam, xy, scale, residual);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& xy, double focal, double sigma) {
    return new ceres::AutoDiffCostFunction<RigCameraReprojectionError, 2, 4, 3, 3>(
        new RigCameraReprojectionError(xy, focal, sigma));
  }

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

// --- Analytic cost functions -------------------------------------------------

// Eigen's q * x does not normalise q: it evaluates x + 2 w (u × x) +
// 2 u × (u × x), u = q.vec(), the rotation for a unit q and for any other q
// not a rotation at all. The derivatives below are those of that formula, for
// any q, so that they agree with automatic differentiation of q * x (the
// optimiser steps on the unit sphere, but a caller may evaluate off it).

// d(q * x)/dx = I + 2 w [u]× + 2 [u]×², the rotation matrix when q is unit.
inline Eigen::Matrix3d QuaternionTimesPointJacobianWrtPoint(const Eigen::Quaterniond& q) {
  const Eigen::Matrix3d u_cross = CrossProductMatrix(q.vec());
  return Eigen::Matrix3d::Identity() + 2 * q.w() * u_cross + 2 * u_cross * u_cross;
}

// d(q * x)/d(q.x, q.y, q.z, q.w), columns in Eigen's coefficient order. With
// u × (u × x) = u (u·x) - x (u·u): d/du = -2 w [x]× + 2 (u·x) I + 2 u xᵀ -
// 4 x uᵀ and d/dw = 2 u × x.
inline Eigen::Matrix<double, 3, 4> QuaternionTimesPointJacobianWrtCoeffs(
    const Eigen::Quaterniond& q, const Eigen::Vector3d& x) {
  const Eigen::Vector3d u = q.vec();
  Eigen::Matrix<double, 3, 4> jacobian;
  jacobian.leftCols<3>() = -2 * q.w() * CrossProductMatrix(x) +
                           2 * u.dot(x) * Eigen::Matrix3d::Identity() + 2 * u * x.transpose() -
                           4 * x * u.transpose();
  jacobian.col(3) = 2 * u.cross(x);
  return jacobian;
}

// d(q.conjugate() * x)/d(q.x, q.y, q.z, q.w): the conjugate (-u, w) in the
// formula above, its vector part's columns negated by the chain rule.
inline Eigen::Matrix<double, 3, 4> QuaternionConjugateTimesPointJacobianWrtCoeffs(
    const Eigen::Quaterniond& q, const Eigen::Vector3d& x) {
  Eigen::Matrix<double, 3, 4> jacobian = QuaternionTimesPointJacobianWrtCoeffs(q.conjugate(), x);
  jacobian.leftCols<3>() *= -1;
  return jacobian;
}

// d(scale * pi(p))/dp, pi(p) = (p_x / p_z, p_y / p_z).
inline Eigen::Matrix<double, 2, 3> NormalisedImageJacobian(const Eigen::Vector3d& in_cam,
                                                           double scale) {
  const double inv_z = 1 / in_cam.z();
  Eigen::Matrix<double, 2, 3> jacobian;
  jacobian << 1, 0, -in_cam.x() * inv_z, 0, 1, -in_cam.y() * inv_z;
  return scale * inv_z * jacobian;
}

// A Jacobian block as Ceres lays it out: row-major, residuals by parameters.
// (A one-row block is a row vector, which Eigen requires to be row-major.)
// Written JacobianBlock<r, c>{jacobians[i]} = ...: with parentheses the
// statement would declare an array.
template <int kRows, int kCols>
using JacobianBlock = Eigen::Map<Eigen::Matrix<double, kRows, kCols, Eigen::RowMajor>>;

// The analytic costs evaluate their residual with the functor's own
// expressions (so the values are those of the functor) and then chain the
// derivatives back through the same intermediate points. A block's Jacobian
// is written only where Ceres asks for it (jacobians[i] != nullptr).

// The blocks of a residual on the point in the rig frame, rig_from_world *
// point_in_world, given its derivative d_in_rig there: with respect to the
// rig's rotation (4), translation (3) and the point (3): blocks 0 to 2,
// where asked for (any further blocks are the caller's).
inline void WriteRigPoseAndPointBlocks(const Eigen::Matrix<double, 2, 3>& d_in_rig,
                                       const Eigen::Map<const Eigen::Quaterniond>& rig_from_world,
                                       const Eigen::Vector3d& point_in_world, double** jacobians) {
  if (jacobians[0] != nullptr) {
    JacobianBlock<2, 4>{jacobians[0]} =
        d_in_rig * QuaternionTimesPointJacobianWrtCoeffs(rig_from_world, point_in_world);
  }
  if (jacobians[1] != nullptr) JacobianBlock<2, 3>{jacobians[1]} = d_in_rig;
  if (jacobians[2] != nullptr) {
    JacobianBlock<2, 3>{jacobians[2]} = d_in_rig * QuaternionTimesPointJacobianWrtPoint(rig_from_world);
  }
}

// ReprojectionError with analytic Jacobians. Parameters: rig_from_world
// rotation (4), translation (3), point in world (3).
class ReprojectionCost : public ceres::SizedCostFunction<2, 4, 3, 3> {
 public:
  ReprojectionCost(const Rigid3d& cam_from_rig, const Eigen::Vector2d& xy, double focal,
                   double sigma)
      : error_(cam_from_rig, xy, focal, sigma) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const Eigen::Map<const Eigen::Quaterniond> rig_from_world(parameters[0]);
    const Eigen::Vector3d point_in_world(parameters[2][0], parameters[2][1], parameters[2][2]);
    const Eigen::Vector3d in_rig = Apply(parameters[0], parameters[1], point_in_world);
    const Eigen::Vector3d in_cam = error_.cam_rotation * in_rig + error_.cam_translation;
    NormalisedImageResidual(in_cam, error_.xy, error_.scale, residuals);
    if (jacobians == nullptr) return true;
    WriteRigPoseAndPointBlocks(
        NormalisedImageJacobian(in_cam, error_.scale) * error_.cam_rotation, rig_from_world,
        point_in_world, jacobians);
    return true;
  }

 private:
  ReprojectionError error_;
};

// RigCameraReprojectionError with analytic Jacobians. Parameters:
// rig_from_world rotation (4), translation (3), point in world (3).
class RigCameraReprojectionCost : public ceres::SizedCostFunction<2, 4, 3, 3> {
 public:
  RigCameraReprojectionCost(const Eigen::Vector2d& xy, double focal, double sigma)
      : error_(xy, focal, sigma) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const Eigen::Map<const Eigen::Quaterniond> rig_from_world(parameters[0]);
    const Eigen::Vector3d point_in_world(parameters[2][0], parameters[2][1], parameters[2][2]);
    const Eigen::Vector3d in_cam = Apply(parameters[0], parameters[1], point_in_world);
    NormalisedImageResidual(in_cam, error_.xy, error_.scale, residuals);
    if (jacobians == nullptr) return true;
    WriteRigPoseAndPointBlocks(NormalisedImageJacobian(in_cam, error_.scale), rig_from_world,
                               point_in_world, jacobians);
    return true;
  }

 private:
  RigCameraReprojectionError error_;
};

// RightCameraReprojectionError with analytic Jacobians. Parameters:
// rig_from_world rotation (4), translation (3), point in world (3),
// right_from_rig rotation (4).
class RightCameraReprojectionCost : public ceres::SizedCostFunction<2, 4, 3, 3, 4> {
 public:
  RightCameraReprojectionCost(const Eigen::Vector3d& right_center_in_rig,
                              const Eigen::Vector2d& xy, double focal, double sigma)
      : error_(right_center_in_rig, xy, focal, sigma) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const Eigen::Map<const Eigen::Quaterniond> rig_from_world(parameters[0]);
    const Eigen::Map<const Eigen::Quaterniond> right_from_rig(parameters[3]);
    const Eigen::Vector3d point_in_world(parameters[2][0], parameters[2][1], parameters[2][2]);
    const Eigen::Vector3d in_rig = Apply(parameters[0], parameters[1], point_in_world);
    // The point relative to the right camera's centre, still in rig axes.
    const Eigen::Vector3d from_center = in_rig - error_.right_center_in_rig;
    const Eigen::Vector3d in_cam = right_from_rig * from_center;
    NormalisedImageResidual(in_cam, error_.xy, error_.scale, residuals);
    if (jacobians == nullptr) return true;
    const Eigen::Matrix<double, 2, 3> d_in_cam = NormalisedImageJacobian(in_cam, error_.scale);
    const Eigen::Matrix<double, 2, 3> d_in_rig =
        d_in_cam * QuaternionTimesPointJacobianWrtPoint(right_from_rig);
    WriteRigPoseAndPointBlocks(d_in_rig, rig_from_world, point_in_world, jacobians);
    if (jacobians[3] != nullptr) {
      JacobianBlock<2, 4>{jacobians[3]} =
          d_in_cam * QuaternionTimesPointJacobianWrtCoeffs(right_from_rig, from_center);
    }
    return true;
  }

 private:
  RightCameraReprojectionError error_;
};

// LidarPointToPlaneError with analytic Jacobians. Parameters:
// rig_a_from_world (4, 3), rig_b_from_world (4, 3), lidar_from_rig (4, 3).
// lidar_from_rig enters twice (out of scan a, into scan b); its Jacobian is
// the sum of the two paths.
class LidarPointToPlaneCost : public ceres::SizedCostFunction<1, 4, 3, 4, 3, 4, 3> {
 public:
  LidarPointToPlaneCost(const Eigen::Vector3d& point_in_lidar_a,
                        const Eigen::Vector3d& plane_center_in_lidar_b,
                        const Eigen::Vector3d& plane_normal_in_lidar_b, double sigma)
      : error_(point_in_lidar_a, plane_center_in_lidar_b, plane_normal_in_lidar_b, sigma) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const double* rig_a_q = parameters[0];
    const double* rig_a_t = parameters[1];
    const double* rig_b_q = parameters[2];
    const double* rig_b_t = parameters[3];
    const double* lidar_q = parameters[4];
    const double* lidar_t = parameters[5];
    const Eigen::Vector3d in_rig_a = ApplyInverse(lidar_q, lidar_t, error_.point_in_lidar_a);
    const Eigen::Vector3d in_world = ApplyInverse(rig_a_q, rig_a_t, in_rig_a);
    const Eigen::Vector3d in_rig_b = Apply(rig_b_q, rig_b_t, in_world);
    const Eigen::Vector3d in_lidar_b = Apply(lidar_q, lidar_t, in_rig_b);
    residuals[0] = error_.inv_sigma * error_.normal.dot(in_lidar_b - error_.center);
    if (jacobians == nullptr) return true;
    const Eigen::Map<const Eigen::Quaterniond> rig_a_from_world(rig_a_q);
    const Eigen::Map<const Eigen::Quaterniond> rig_b_from_world(rig_b_q);
    const Eigen::Map<const Eigen::Quaterniond> lidar_from_rig(lidar_q);
    const Eigen::Map<const Eigen::Vector3d> lidar_translation(lidar_t);
    const Eigen::Map<const Eigen::Vector3d> rig_a_translation(rig_a_t);
    // Gradients of the residual (row vectors) with respect to each
    // intermediate point, from the plane back to scan a.
    const Eigen::RowVector3d d_in_lidar_b = error_.inv_sigma * error_.normal.transpose();
    const Eigen::RowVector3d d_in_rig_b =
        d_in_lidar_b * QuaternionTimesPointJacobianWrtPoint(lidar_from_rig);
    const Eigen::RowVector3d d_in_world =
        d_in_rig_b * QuaternionTimesPointJacobianWrtPoint(rig_b_from_world);
    // in_world = conj(q_a) * (in_rig_a - t_a).
    const Eigen::Vector3d in_rig_a_centred = in_rig_a - rig_a_translation;
    const Eigen::RowVector3d d_in_rig_a =
        d_in_world * QuaternionTimesPointJacobianWrtPoint(rig_a_from_world.conjugate());
    if (jacobians[0] != nullptr) {
      JacobianBlock<1, 4>{jacobians[0]} =
          d_in_world *
          QuaternionConjugateTimesPointJacobianWrtCoeffs(rig_a_from_world, in_rig_a_centred);
    }
    if (jacobians[1] != nullptr) JacobianBlock<1, 3>{jacobians[1]} = -d_in_rig_a;
    if (jacobians[2] != nullptr) {
      JacobianBlock<1, 4>{jacobians[2]} =
          d_in_rig_b * QuaternionTimesPointJacobianWrtCoeffs(rig_b_from_world, in_world);
    }
    if (jacobians[3] != nullptr) JacobianBlock<1, 3>{jacobians[3]} = d_in_rig_b;
    // in_rig_a = conj(q_l) * (p_a - t_l), and in_lidar_b = q_l * in_rig_b + t_l.
    const Eigen::Vector3d point_centred = error_.point_in_lidar_a - lidar_translation;
    if (jacobians[4] != nullptr) {
      JacobianBlock<1, 4>{jacobians[4]} =
          d_in_lidar_b * QuaternionTimesPointJacobianWrtCoeffs(lidar_from_rig, in_rig_b) +
          d_in_rig_a *
              QuaternionConjugateTimesPointJacobianWrtCoeffs(lidar_from_rig, point_centred);
    }
    if (jacobians[5] != nullptr) {
      JacobianBlock<1, 3>{jacobians[5]} =
          d_in_lidar_b -
          d_in_rig_a * QuaternionTimesPointJacobianWrtPoint(lidar_from_rig.conjugate());
    }
    return true;
  }

 private:
  LidarPointToPlaneError error_;
};

// JointPointToPlaneError with analytic Jacobians. Parameters: point in world
// (3), rig_from_world (4, 3), lidar_from_rig (4, 3).
// JointPointToPlaneError's residual and, where asked for (jacobians and
// jacobians[i] not null), its one-row Jacobian blocks.
inline void EvaluateJointPointToPlane(const JointPointToPlaneError& error,
                                      double const* const* parameters, double* residuals,
                                      double** jacobians) {
  const Eigen::Vector3d point_in_world(parameters[0][0], parameters[0][1], parameters[0][2]);
  const Eigen::Vector3d in_rig = Apply(parameters[1], parameters[2], point_in_world);
  const Eigen::Vector3d in_lidar = Apply(parameters[3], parameters[4], in_rig);
  residuals[0] = error.inv_sigma * error.normal.dot(in_lidar - error.center);
  if (jacobians == nullptr) return;
  const Eigen::Map<const Eigen::Quaterniond> rig_from_world(parameters[1]);
  const Eigen::Map<const Eigen::Quaterniond> lidar_from_rig(parameters[3]);
  const Eigen::RowVector3d d_in_lidar = error.inv_sigma * error.normal.transpose();
  const Eigen::RowVector3d d_in_rig =
      d_in_lidar * QuaternionTimesPointJacobianWrtPoint(lidar_from_rig);
  if (jacobians[0] != nullptr) {
    JacobianBlock<1, 3>{jacobians[0]} =
        d_in_rig * QuaternionTimesPointJacobianWrtPoint(rig_from_world);
  }
  if (jacobians[1] != nullptr) {
    JacobianBlock<1, 4>{jacobians[1]} =
        d_in_rig * QuaternionTimesPointJacobianWrtCoeffs(rig_from_world, point_in_world);
  }
  if (jacobians[2] != nullptr) JacobianBlock<1, 3>{jacobians[2]} = d_in_rig;
  if (jacobians[3] != nullptr) {
    JacobianBlock<1, 4>{jacobians[3]} =
        d_in_lidar * QuaternionTimesPointJacobianWrtCoeffs(lidar_from_rig, in_rig);
  }
  if (jacobians[4] != nullptr) JacobianBlock<1, 3>{jacobians[4]} = d_in_lidar;
}

class JointPointToPlaneCost : public ceres::SizedCostFunction<1, 3, 4, 3, 4, 3> {
 public:
  JointPointToPlaneCost(const Eigen::Vector3d& plane_center_in_lidar,
                        const Eigen::Vector3d& plane_normal_in_lidar, double sigma)
      : error_(plane_center_in_lidar, plane_normal_in_lidar, sigma) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    EvaluateJointPointToPlane(error_, parameters, residuals, jacobians);
    return true;
  }

 private:
  JointPointToPlaneError error_;
};

// JointPointToPlaneCost with a second residual that is always zero, for the
// bundle adjustment: every residual block that holds a visual point then has
// two rows, as the camera ones do, and Ceres' Schur elimination takes its
// fixed-size <2, 3, 3> code (two rows, points of 3, pose blocks of tangent
// size 3) instead of the dynamic one that rows of one and two entries need.
// The cost and the solution are the same.
class TwoRowJointPointToPlaneCost : public ceres::SizedCostFunction<2, 3, 4, 3, 4, 3> {
 public:
  TwoRowJointPointToPlaneCost(const Eigen::Vector3d& plane_center_in_lidar,
                              const Eigen::Vector3d& plane_normal_in_lidar, double sigma)
      : error_(plane_center_in_lidar, plane_normal_in_lidar, sigma) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    residuals[1] = 0;
    if (jacobians == nullptr) {
      EvaluateJointPointToPlane(error_, parameters, residuals, nullptr);
      return true;
    }
    // Row 0 of each row-major 2 x size block is the one-row cost's
    // Jacobian; row 1 is zero.
    constexpr int kSizes[5] = {3, 4, 3, 4, 3};
    double* row0[5];
    for (int i = 0; i < 5; ++i) row0[i] = jacobians[i];
    EvaluateJointPointToPlane(error_, parameters, residuals, row0);
    for (int i = 0; i < 5; ++i) {
      if (jacobians[i] != nullptr) std::fill_n(jacobians[i] + kSizes[i], kSizes[i], 0.0);
    }
    return true;
  }

 private:
  // The error's data, not a JointPointToPlaneCost (a CostFunction with its
  // own vector of block sizes: 72 bytes more per residual).
  JointPointToPlaneError error_;
};

}  // namespace colmap_lidar
