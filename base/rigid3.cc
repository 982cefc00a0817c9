#include "base/rigid3.h"

#include <Eigen/Eigenvalues>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace colmap_lidar {
namespace {

// V(omega) = I + (1 - cos a) / a^2 W + (a - sin a) / a^3 W^2, W = [omega]x.
Eigen::Matrix3d LeftJacobianSO3(const Eigen::Vector3d& omega) {
  const double angle = omega.norm();
  const Eigen::Matrix3d w = CrossProductMatrix(omega);
  if (angle < 1e-8) {
    return Eigen::Matrix3d::Identity() + 0.5 * w + w * w / 6.0;
  }
  const double a2 = angle * angle;
  return Eigen::Matrix3d::Identity() + (1.0 - std::cos(angle)) / a2 * w +
         (angle - std::sin(angle)) / (a2 * angle) * w * w;
}

}  // namespace

Rigid3d Rigid3d::Inverse() const {
  const Eigen::Quaterniond inv = rotation.conjugate();
  return Rigid3d(inv, -(inv * translation));
}

Matrix3x4d Rigid3d::ToMatrix() const {
  Matrix3x4d m;
  m.leftCols<3>() = rotation.toRotationMatrix();
  m.col(3) = translation;
  return m;
}

Eigen::Matrix4d Rigid3d::ToMatrix4() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topRows<3>() = ToMatrix();
  return m;
}

Vector7d Rigid3d::ToParams() const {
  Vector7d p;
  p << rotation.w(), rotation.x(), rotation.y(), rotation.z(), translation.x(),
      translation.y(), translation.z();
  return p;
}

Rigid3d Rigid3d::FromParams(const Vector7d& params) {
  return FromParams(params.data());
}

Rigid3d Rigid3d::FromParams(const double* p) {
  for (int i = 0; i < 7; ++i) {
    if (!std::isfinite(p[i])) {
      throw std::invalid_argument("rigid transform has a non-finite value at "
                                  "index " + std::to_string(i));
    }
  }
  Eigen::Quaterniond q(p[0], p[1], p[2], p[3]);
  const double norm = q.norm();
  if (norm < 1e-12) {
    throw std::invalid_argument("rigid transform has a zero quaternion");
  }
  // A quaternion that is unit to rounding is kept bit for bit, so that a
  // model written and read back is the same model; renormalising it would
  // move its last bits on every round trip.
  if (std::abs(norm - 1.0) > 8.0 * std::numeric_limits<double>::epsilon()) {
    q.coeffs() /= norm;
  }
  return Rigid3d(q, Eigen::Vector3d(p[4], p[5], p[6]));
}

Rigid3d Rigid3d::FromMatrix(const Matrix3x4d& matrix) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(
      matrix.leftCols<3>(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) {
    Eigen::Matrix3d u = svd.matrixU();
    u.col(2) *= -1;
    r = u * svd.matrixV().transpose();
  }
  return Rigid3d(Eigen::Quaterniond(r).normalized(), matrix.col(3));
}

Eigen::Quaterniond QuaternionFromRotationVector(const Eigen::Vector3d& omega) {
  const double angle = omega.norm();
  if (angle < 1e-12) {
    // First-order expansion keeps the map smooth at the identity.
    return Eigen::Quaterniond(1.0, 0.5 * omega.x(), 0.5 * omega.y(),
                              0.5 * omega.z())
        .normalized();
  }
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, omega / angle));
}

Eigen::Vector3d RotationVectorFromQuaternion(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0) q.coeffs() *= -1;  // angle in [0, pi]
  const double sin_half = q.vec().norm();
  if (sin_half < 1e-12) return 2.0 * q.vec();
  const double angle = 2.0 * std::atan2(sin_half, q.w());
  return q.vec() * (angle / sin_half);
}

Vector6d Log(const Rigid3d& transform) {
  const Eigen::Vector3d omega = RotationVectorFromQuaternion(transform.rotation);
  Vector6d twist;
  twist.head<3>() = LeftJacobianSO3(omega).inverse() * transform.translation;
  twist.tail<3>() = omega;
  return twist;
}

Rigid3d Exp(const Vector6d& twist) {
  const Eigen::Vector3d omega = twist.tail<3>();
  return Rigid3d(QuaternionFromRotationVector(omega),
                 LeftJacobianSO3(omega) * twist.head<3>());
}

double RotationAngleDeg(const Eigen::Quaterniond& rotation) {
  return RotationVectorFromQuaternion(rotation).norm() * 180.0 / M_PI;
}

double RotationDistanceDeg(const Eigen::Quaterniond& a,
                           const Eigen::Quaterniond& b) {
  return RotationAngleDeg(a.conjugate() * b);
}

Eigen::Matrix3d CrossProductMatrix(const Eigen::Vector3d& a) {
  Eigen::Matrix3d m;
  m << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
  return m;
}

Matrix6d Adjoint(const Rigid3d& transform) {
  const Eigen::Matrix3d r = transform.rotation.normalized().toRotationMatrix();
  Matrix6d adjoint = Matrix6d::Zero();
  adjoint.topLeftCorner<3, 3>() = r;
  adjoint.topRightCorner<3, 3>() = CrossProductMatrix(transform.translation) * r;
  adjoint.bottomRightCorner<3, 3>() = r;
  return adjoint;
}

bool IsSymmetricPositiveDefinite(const Eigen::Matrix<double, 6, 6>& m) {
  if (!m.allFinite() || !((m - m.transpose()).norm() <= 1e-9 * m.norm())) return false;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eigen(m);
  return eigen.eigenvalues().minCoeff() > 0;
}

}  // namespace colmap_lidar
