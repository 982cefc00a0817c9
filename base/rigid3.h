// A rigid transform in 3D: unit quaternion + translation.
//
// Naming follows COLMAP: a variable `b_from_a` maps points expressed in frame
// `a` into frame `b` (x_b = b_from_a * x_a). Composition reads right to left:
// c_from_a = c_from_b * b_from_a.
//
// File conventions (COLMAP sparse models, databases, rig configs): quaternions
// are stored w first, as [qw, qx, qy, qz], followed by [tx, ty, tz].
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace colmap_lidar {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector7d = Eigen::Matrix<double, 7, 1>;
using Matrix3x4d = Eigen::Matrix<double, 3, 4>;

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation)
      : rotation(rotation), translation(translation) {}

  // x_target = R * x_source + t.
  Eigen::Vector3d operator*(const Eigen::Vector3d& point) const {
    return rotation * point + translation;
  }
  // (this * other)(x) = this(other(x)).
  Rigid3d operator*(const Rigid3d& other) const {
    return Rigid3d(rotation * other.rotation,
                   rotation * other.translation + translation);
  }

  Rigid3d Inverse() const;
  // [R | t].
  Matrix3x4d ToMatrix() const;
  Eigen::Matrix4d ToMatrix4() const;

  // [qw, qx, qy, qz, tx, ty, tz], the order of COLMAP's files.
  Vector7d ToParams() const;
  // Inverse of ToParams. The quaternion is normalised unless it is unit to
  // rounding (then kept bit for bit, so write-then-read is lossless); throws
  // std::invalid_argument for non-finite values or a zero quaternion.
  static Rigid3d FromParams(const Vector7d& params);
  static Rigid3d FromParams(const double* params);
  // From a 3x4 [R | t]; R is projected onto SO(3).
  static Rigid3d FromMatrix(const Matrix3x4d& matrix);
};

// SE(3) logarithm: the twist [rho; omega] (translation part first, then the
// rotation vector in radians) with T = Exp([rho; omega]) and
// t = V(omega) * rho. Exact inverse of Exp for rotation angles below pi.
Vector6d Log(const Rigid3d& transform);
Rigid3d Exp(const Vector6d& twist);

// [a]x, the matrix of a x (.).
Eigen::Matrix3d CrossProductMatrix(const Eigen::Vector3d& a);

// The adjoint of `transform` on twists in Log's order [rho; omega]:
// transform * Exp(delta) = Exp(Adjoint(transform) * delta) * transform, so
// a left-perturbation covariance S of b_from_a becomes Ad S Ad^T when
// c_from_b = transform is composed in front of it:
//   Ad = [R, [t]x R; 0, R].
Matrix6d Adjoint(const Rigid3d& transform);

// SO(3) helpers.
Eigen::Quaterniond QuaternionFromRotationVector(const Eigen::Vector3d& omega);
Eigen::Vector3d RotationVectorFromQuaternion(const Eigen::Quaterniond& q);

// Whether a 6x6 matrix (a pose's covariance) is finite, symmetric (to 1e-9
// of its norm) and positive definite.
bool IsSymmetricPositiveDefinite(const Eigen::Matrix<double, 6, 6>& m);

// Angle of the rotation of `transform` in degrees, in [0, 180].
double RotationAngleDeg(const Eigen::Quaterniond& rotation);
// Angle in degrees between two rotations, in [0, 180].
double RotationDistanceDeg(const Eigen::Quaterniond& a,
                           const Eigen::Quaterniond& b);

// A rigid transform plus uniform scale: target = s * R * source + t.
struct Sim3d {
  double scale = 1.0;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& point) const {
    return scale * (rotation * point) + translation;
  }
};

}  // namespace colmap_lidar
