#include "base/rigid3.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <unsupported/Eigen/MatrixFunctions>

namespace colmap_lidar {
namespace {

Rigid3d RandomRigid(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  return Rigid3d(q, Eigen::Vector3d(n(rng), n(rng), n(rng)));
}

// The 4x4 matrix of a twist [rho; omega]: [[omega]x rho; 0 0].
Eigen::Matrix4d TwistMatrix(const Vector6d& twist) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  const Eigen::Vector3d w = twist.tail<3>();
  m.block<3, 3>(0, 0) << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  m.block<3, 1>(0, 3) = twist.head<3>();
  return m;
}

TEST(Rigid3, CompositionActsRightToLeft) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    const Rigid3d c_from_b = RandomRigid(rng);
    const Rigid3d b_from_a = RandomRigid(rng);
    const Eigen::Vector3d point_in_a(0.3, -1.2, 2.5);
    const Rigid3d c_from_a = c_from_b * b_from_a;
    EXPECT_LT((c_from_a * point_in_a - c_from_b * (b_from_a * point_in_a)).norm(), 1e-12);
    EXPECT_LT((c_from_a.ToMatrix4() - c_from_b.ToMatrix4() * b_from_a.ToMatrix4())
                  .norm(), 1e-12);
  }
}

TEST(Rigid3, InverseUndoesTheTransform) {
  std::mt19937 rng(8);
  for (int trial = 0; trial < 50; ++trial) {
    const Rigid3d b_from_a = RandomRigid(rng);
    const Rigid3d identity = b_from_a.Inverse() * b_from_a;
    EXPECT_LT(identity.translation.norm(), 1e-12);
    EXPECT_LT(RotationAngleDeg(identity.rotation), 1e-9);
  }
}

TEST(Rigid3, ExpMatchesTheMatrixExponential) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  for (int trial = 0; trial < 50; ++trial) {
    Vector6d twist;
    for (int i = 0; i < 6; ++i) twist[i] = u(rng);
    const Eigen::Matrix4d expected = TwistMatrix(twist).exp();
    EXPECT_LT((Exp(twist).ToMatrix4() - expected).norm(), 1e-10) << twist.transpose();
  }
}

TEST(Rigid3, LogInvertsExpUpToAngleNearPi) {
  std::mt19937 rng(10);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    Vector6d twist;
    for (int i = 0; i < 6; ++i) twist[i] = u(rng);
    // Scale the rotation part to angles from 0 up to 0.99 pi.
    const double angle = 0.99 * M_PI * (trial / 200.0);
    twist.tail<3>() = twist.tail<3>().normalized() * angle;
    EXPECT_LT((Log(Exp(twist)) - twist).norm(), 1e-9) << twist.transpose();
  }
  // Tiny rotations take the series branch.
  Vector6d small;
  small << 0.1, -0.2, 0.3, 1e-10, -2e-10, 3e-10;
  EXPECT_LT((Log(Exp(small)) - small).norm(), 1e-15);
}

TEST(Rigid3, LogOfKnownTransforms) {
  // Pure translation: rho = t.
  const Rigid3d shift(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 2, 3));
  Vector6d expected;
  expected << 1, 2, 3, 0, 0, 0;
  EXPECT_LT((Log(shift) - expected).norm(), 1e-15);
  // 90 degrees about z, no translation: omega = (0, 0, pi/2).
  const Rigid3d turn(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ())),
                     Eigen::Vector3d::Zero());
  expected << 0, 0, 0, 0, 0, M_PI / 2;
  EXPECT_LT((Log(turn) - expected).norm(), 1e-15);
  // A screw: 90 degrees about z while moving 2 m along z: rho = (0, 0, 2).
  const Rigid3d screw(turn.rotation, Eigen::Vector3d(0, 0, 2));
  expected << 0, 0, 2, 0, 0, M_PI / 2;
  EXPECT_LT((Log(screw) - expected).norm(), 1e-15);
}

TEST(Rigid3, ParamsAreWFirstAndRoundTrip) {
  // 180 degrees about x: q = (w=0, x=1, y=0, z=0) maps y to -y.
  const double params[7] = {0, 1, 0, 0, 5, 6, 7};
  const Rigid3d t = Rigid3d::FromParams(params);
  EXPECT_LT((t * Eigen::Vector3d(0, 1, 0) - Eigen::Vector3d(5, 5, 7)).norm(), 1e-15);
  Vector7d expected;
  expected << 0, 1, 0, 0, 5, 6, 7;
  EXPECT_EQ(t.ToParams(), expected);
  // A non-unit quaternion is normalised.
  const double scaled[7] = {2, 0, 0, 0, 0, 0, 0};
  EXPECT_DOUBLE_EQ(Rigid3d::FromParams(scaled).rotation.w(), 1.0);
}

// A model written and read back must give the same bits: a quaternion that is
// unit to rounding is kept as it is, since renormalising it can move its last
// bit on every round trip (COLMAP's own models failed such a comparison).
TEST(Rigid3, ParamsOfAUnitQuaternionRoundTripBitForBit) {
  std::mt19937 rng(7);
  int changed_by_renormalising = 0;
  for (int i = 0; i < 2000; ++i) {
    const Vector7d params = RandomRigid(rng).ToParams();
    EXPECT_EQ(Rigid3d::FromParams(params).ToParams(), params) << "sample " << i;
    Eigen::Quaterniond q(params[0], params[1], params[2], params[3]);
    q.coeffs() /= q.norm();
    if (q.coeffs() != Eigen::Quaterniond(params[0], params[1], params[2], params[3]).coeffs()) {
      ++changed_by_renormalising;
    }
  }
  // The case the rule exists for does occur among these samples.
  EXPECT_GT(changed_by_renormalising, 0);
}

TEST(Rigid3, FromParamsRejectsBadValues) {
  const double zero_q[7] = {0, 0, 0, 0, 1, 2, 3};
  EXPECT_THROW(Rigid3d::FromParams(zero_q), std::invalid_argument);
  const double nan_t[7] = {1, 0, 0, 0, 1, NAN, 3};
  EXPECT_THROW(Rigid3d::FromParams(nan_t), std::invalid_argument);
}

TEST(Rigid3, FromMatrixProjectsOntoRotations) {
  std::mt19937 rng(11);
  const Rigid3d t = RandomRigid(rng);
  Matrix3x4d m = t.ToMatrix();
  m(0, 0) += 1e-9;  // slightly off SO(3)
  const Rigid3d back = Rigid3d::FromMatrix(m);
  EXPECT_LT(RotationDistanceDeg(back.rotation, t.rotation), 1e-6);
  EXPECT_LT((back.translation - t.translation).norm(), 1e-15);
}

TEST(Rigid3, RotationAngleOfKnownRotations) {
  EXPECT_NEAR(RotationAngleDeg(Eigen::Quaterniond(
                  Eigen::AngleAxisd(0.5, Eigen::Vector3d(1, 1, 0).normalized()))),
              0.5 * 180 / M_PI, 1e-12);
  // q and -q are the same rotation.
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()));
  Eigen::Quaterniond minus_q = q;
  minus_q.coeffs() *= -1;
  EXPECT_NEAR(RotationDistanceDeg(q, minus_q), 0.0, 1e-9);
  EXPECT_NEAR(RotationAngleDeg(Eigen::Quaterniond(0, 0, 0, 1)), 180.0, 1e-12);
}

// A pose's covariance: finite, symmetric, positive definite; each way of
// failing is refused.
TEST(Rigid3, SymmetricPositiveDefiniteCovariances) {
  using Matrix6d = Eigen::Matrix<double, 6, 6>;
  Matrix6d m = Matrix6d::Identity() * 1e-6;
  m(0, 3) = m(3, 0) = 5e-7;  // correlated, still positive definite
  EXPECT_TRUE(IsSymmetricPositiveDefinite(m));
  Matrix6d asymmetric = m;
  asymmetric(0, 3) = 9e-7;
  EXPECT_FALSE(IsSymmetricPositiveDefinite(asymmetric));
  Matrix6d indefinite = m;
  indefinite(0, 3) = indefinite(3, 0) = 2e-6;  // eigenvalue 1e-6 - 2e-6 < 0
  EXPECT_FALSE(IsSymmetricPositiveDefinite(indefinite));
  Matrix6d singular = m;
  singular(5, 5) = 0;
  EXPECT_FALSE(IsSymmetricPositiveDefinite(singular));
  Matrix6d not_finite = m;
  not_finite(2, 2) = std::nan("");
  EXPECT_FALSE(IsSymmetricPositiveDefinite(not_finite));
}

}  // namespace
}  // namespace colmap_lidar
