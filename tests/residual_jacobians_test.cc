// The analytic cost functions of stereo_rig/residuals.h (ReprojectionCost,
// RigCameraReprojectionCost, RightCameraReprojectionCost,
// LidarPointToPlaneCost, JointPointToPlaneCost)
// against Ceres' automatic differentiation of their functors (the functors'
// Create()): the same residuals and the same Jacobian blocks, to 1e-9 of each
// block's largest entry, at random poses (unit and non-unit quaternions),
// points near and far, and planes; and evaluation with only some Jacobian
// blocks asked for.
#include "stereo_rig/residuals.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace colmap_lidar {
namespace {

constexpr double kRelativeTolerance = 1e-9;
constexpr int kNumCases = 12;

using ParameterBlocks = std::vector<std::vector<double>>;

// One evaluation of a cost function: the residuals and each parameter
// block's row-major Jacobian (empty where it was not asked for).
struct Evaluation {
  std::vector<double> residuals;
  std::vector<std::vector<double>> jacobians;
};

// Evaluates `cost` at `blocks`. `wanted[i]` says whether block i's Jacobian
// is asked for (jacobians[i] == nullptr otherwise); an empty `wanted` asks
// for all, and `with_jacobians` false passes jacobians == nullptr itself.
Evaluation EvaluateCost(const ceres::CostFunction& cost, const ParameterBlocks& blocks,
                        const std::vector<bool>& wanted = {}, bool with_jacobians = true) {
  const std::vector<int32_t>& sizes = cost.parameter_block_sizes();
  EXPECT_EQ(sizes.size(), blocks.size());
  std::vector<const double*> parameters;
  for (size_t i = 0; i < blocks.size(); ++i) {
    EXPECT_EQ(static_cast<size_t>(sizes[i]), blocks[i].size());
    parameters.push_back(blocks[i].data());
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Evaluation evaluation;
  evaluation.residuals.assign(static_cast<size_t>(cost.num_residuals()), nan);
  evaluation.jacobians.resize(blocks.size());
  std::vector<double*> jacobians(blocks.size(), nullptr);
  for (size_t i = 0; i < blocks.size(); ++i) {
    if (!wanted.empty() && !wanted[i]) continue;
    // NaN-filled, so that an entry the cost leaves unwritten fails the test.
    evaluation.jacobians[i].assign(static_cast<size_t>(cost.num_residuals() * sizes[i]), nan);
    jacobians[i] = evaluation.jacobians[i].data();
  }
  EXPECT_TRUE(cost.Evaluate(parameters.data(), evaluation.residuals.data(),
                            with_jacobians ? jacobians.data() : nullptr));
  if (!with_jacobians) {
    for (std::vector<double>& jacobian : evaluation.jacobians) jacobian.clear();
  }
  return evaluation;
}

// actual == expected entry by entry, to kRelativeTolerance of expected's
// largest entry (entries that cancel to near zero are held to the block's
// scale, not to their own). An all-zero reference would test nothing.
void ExpectRelativelyEqual(const std::vector<double>& actual, const std::vector<double>& expected,
                           const std::string& what) {
  ASSERT_EQ(actual.size(), expected.size()) << what;
  double scale = 0;
  for (double e : expected) scale = std::max(scale, std::abs(e));
  ASSERT_TRUE(std::isfinite(scale)) << what;
  ASSERT_GT(scale, 0) << what << " is all zeros";
  for (size_t k = 0; k < expected.size(); ++k) {
    EXPECT_LE(std::abs(actual[k] - expected[k]), kRelativeTolerance * scale)
        << what << ", entry " << k << ": " << actual[k] << " vs " << expected[k];
  }
}

// The analytic cost and the reference agree in shape, residuals and every
// Jacobian block.
void ExpectSameEvaluation(const ceres::CostFunction& analytic, const ceres::CostFunction& autodiff,
                          const ParameterBlocks& blocks) {
  ASSERT_EQ(analytic.num_residuals(), autodiff.num_residuals());
  ASSERT_EQ(analytic.parameter_block_sizes(), autodiff.parameter_block_sizes());
  const Evaluation a = EvaluateCost(analytic, blocks);
  const Evaluation b = EvaluateCost(autodiff, blocks);
  ExpectRelativelyEqual(a.residuals, b.residuals, "residuals");
  for (size_t i = 0; i < blocks.size(); ++i) {
    ExpectRelativelyEqual(a.jacobians[i], b.jacobians[i],
                          "Jacobian of parameter block " + std::to_string(i));
  }
}

// Random poses and points. Odd cases take a non-unit quaternion (norm 0.6 or
// 1.7), where Eigen's q * x is not a rotation and a derivative that assumes
// one goes wrong.
class Sampler {
 public:
  explicit Sampler(unsigned seed) : rng_(seed) {}

  double Uniform(double low, double high) {
    return std::uniform_real_distribution<double>(low, high)(rng_);
  }
  Eigen::Vector3d Vector(double scale) {
    std::normal_distribution<double> normal(0, scale);
    return Eigen::Vector3d(normal(rng_), normal(rng_), normal(rng_));
  }
  Eigen::Vector3d UnitVector() { return Vector(1).normalized(); }
  Eigen::Quaterniond UnitQuaternion() {
    std::normal_distribution<double> normal(0, 1);
    return Eigen::Quaterniond(normal(rng_), normal(rng_), normal(rng_), normal(rng_)).normalized();
  }
  // Unit for even cases, of norm 0.6 or 1.7 for odd ones.
  Eigen::Quaterniond Quaternion(int sample) {
    Eigen::Quaterniond q = UnitQuaternion();
    if (sample % 2 == 1) q.coeffs() *= (sample % 4 == 1) ? 0.6 : 1.7;
    return q;
  }
  // Depths from 0.2 m to 2 km across the cases.
  static double Depth(int sample) {
    const double depths[] = {0.2, 1.0, 7.0, 60.0, 400.0, 2000.0};
    return depths[sample % 6];
  }

 private:
  std::mt19937 rng_;
};

std::vector<double> Coeffs(const Eigen::Quaterniond& q) {
  return {q.x(), q.y(), q.z(), q.w()};
}
std::vector<double> Coords(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

// The linear map x -> q * x of Eigen's formula, column by column (it is
// linear in x for any q), to place points at a chosen depth.
Eigen::Matrix3d MatrixOf(const Eigen::Quaterniond& q) {
  Eigen::Matrix3d m;
  for (int c = 0; c < 3; ++c) m.col(c) = q * Eigen::Vector3d::Unit(c);
  return m;
}

// A point in front of the camera at `depth`, at up to 0.5 of the focal
// length off axis, and an observation of it a few pixels off.
void PointInCamera(Sampler* sampler, int sample, double focal, Eigen::Vector3d* in_cam,
                   Eigen::Vector2d* xy) {
  const double depth = Sampler::Depth(sample);
  *in_cam = depth * Eigen::Vector3d(sampler->Uniform(-0.5, 0.5), sampler->Uniform(-0.5, 0.5), 1);
  *xy = in_cam->head<2>() / in_cam->z() +
        Eigen::Vector2d(sampler->Uniform(-3, 3), sampler->Uniform(-3, 3)) / focal;
}

// q * x or q.conjugate() * x through Eigen, for Ceres to differentiate.
struct RotatedPoint {
  bool conjugate;
  template <typename T>
  bool operator()(const T* q, const T* x, T* out) const {
    const Eigen::Map<const Eigen::Quaternion<T>> rotation(q);
    const Vector3<T> point(x[0], x[1], x[2]);
    const Vector3<T> result =
        conjugate ? Vector3<T>(rotation.conjugate() * point) : Vector3<T>(rotation * point);
    for (int k = 0; k < 3; ++k) out[k] = result[k];
    return true;
  }
};

TEST(ResidualJacobians, QuaternionTimesPointMatchesAutoDiffOfEigenProductForNonUnitQuaternions) {
  Sampler sampler(11);
  for (int sample = 0; sample < kNumCases; ++sample) {
    SCOPED_TRACE("sample " + std::to_string(sample));
    const Eigen::Quaterniond q = sampler.Quaternion(sample);
    const Eigen::Vector3d x = sampler.Vector(Sampler::Depth(sample));
    for (bool conjugate : {false, true}) {
      SCOPED_TRACE(conjugate ? "conjugate" : "direct");
      ceres::AutoDiffCostFunction<RotatedPoint, 3, 4, 3> autodiff(new RotatedPoint{conjugate});
      const Evaluation reference = EvaluateCost(autodiff, {Coeffs(q), Coords(x)});
      Eigen::Matrix<double, 3, 4, Eigen::RowMajor> d_q =
          conjugate ? QuaternionConjugateTimesPointJacobianWrtCoeffs(q, x)
                    : QuaternionTimesPointJacobianWrtCoeffs(q, x);
      Eigen::Matrix<double, 3, 3, Eigen::RowMajor> d_x =
          QuaternionTimesPointJacobianWrtPoint(conjugate ? q.conjugate() : q);
      ExpectRelativelyEqual(std::vector<double>(d_q.data(), d_q.data() + 12),
                            reference.jacobians[0], "d/dq");
      ExpectRelativelyEqual(std::vector<double>(d_x.data(), d_x.data() + 9),
                            reference.jacobians[1], "d/dx");
    }
  }
}

TEST(ResidualJacobians, ReprojectionCostMatchesAutoDiffAtRandomPosesAndNearAndFarPoints) {
  Sampler sampler(21);
  for (int sample = 0; sample < kNumCases; ++sample) {
    SCOPED_TRACE("sample " + std::to_string(sample));
    const double focal = sampler.Uniform(300, 1500);
    const double sigma = sampler.Uniform(0.5, 2);
    // The camera in the rig is a fixed, normalised rotation; a non-unit one
    // here checks that both costs normalise it alike.
    const Rigid3d cam_from_rig(sampler.Quaternion(sample + 1), sampler.Vector(0.5));
    const Eigen::Quaterniond rig_q = sampler.Quaternion(sample);
    const Eigen::Vector3d rig_t = sampler.Vector(5);
    Eigen::Vector3d in_cam;
    Eigen::Vector2d xy;
    PointInCamera(&sampler, sample, focal, &in_cam, &xy);
    const Eigen::Matrix3d cam_rotation = cam_from_rig.rotation.normalized().toRotationMatrix();
    const Eigen::Vector3d in_rig = cam_rotation.transpose() * (in_cam - cam_from_rig.translation);
    const Eigen::Vector3d point = MatrixOf(rig_q).inverse() * (in_rig - rig_t);

    const ReprojectionCost analytic(cam_from_rig, xy, focal, sigma);
    const std::unique_ptr<ceres::CostFunction> autodiff(
        ReprojectionError::Create(cam_from_rig, xy, focal, sigma));
    ExpectSameEvaluation(analytic, *autodiff, {Coeffs(rig_q), Coords(rig_t), Coords(point)});
  }
}

TEST(ResidualJacobians, RigCameraReprojectionCostMatchesAutoDiffAndTheIdentityCameraCost) {
  Sampler sampler(25);
  for (int sample = 0; sample < kNumCases; ++sample) {
    SCOPED_TRACE("sample " + std::to_string(sample));
    const double focal = sampler.Uniform(300, 1500);
    const double sigma = sampler.Uniform(0.5, 2);
    const Eigen::Quaterniond rig_q = sampler.Quaternion(sample);
    const Eigen::Vector3d rig_t = sampler.Vector(5);
    Eigen::Vector3d in_cam;
    Eigen::Vector2d xy;
    PointInCamera(&sampler, sample, focal, &in_cam, &xy);
    const Eigen::Vector3d point = MatrixOf(rig_q).inverse() * (in_cam - rig_t);

    const RigCameraReprojectionCost analytic(xy, focal, sigma);
    const ParameterBlocks parameters = {Coeffs(rig_q), Coords(rig_t), Coords(point)};
    const std::unique_ptr<ceres::CostFunction> autodiff(
        RigCameraReprojectionError::Create(xy, focal, sigma));
    ExpectSameEvaluation(analytic, *autodiff, parameters);
    // The same numbers as the general cost with the identity for the camera.
    const ReprojectionCost identity_camera(Rigid3d(), xy, focal, sigma);
    ExpectSameEvaluation(analytic, identity_camera, parameters);
  }
}

TEST(ResidualJacobians, RightCameraReprojectionCostMatchesAutoDiffAtRandomPosesAndNearAndFarPts) {
  Sampler sampler(31);
  for (int sample = 0; sample < kNumCases; ++sample) {
    SCOPED_TRACE("sample " + std::to_string(sample));
    const double focal = sampler.Uniform(300, 1500);
    const double sigma = sampler.Uniform(0.5, 2);
    const Eigen::Vector3d right_center_in_rig = sampler.Vector(0.3);
    const Eigen::Quaterniond rig_q = sampler.Quaternion(sample);
    const Eigen::Vector3d rig_t = sampler.Vector(5);
    const Eigen::Quaterniond right_q = sampler.Quaternion(sample + 1);
    Eigen::Vector3d in_cam;
    Eigen::Vector2d xy;
    PointInCamera(&sampler, sample, focal, &in_cam, &xy);
    const Eigen::Vector3d in_rig = MatrixOf(right_q).inverse() * in_cam + right_center_in_rig;
    const Eigen::Vector3d point = MatrixOf(rig_q).inverse() * (in_rig - rig_t);

    const RightCameraReprojectionCost analytic(right_center_in_rig, xy, focal, sigma);
    const std::unique_ptr<ceres::CostFunction> autodiff(
        RightCameraReprojectionError::Create(right_center_in_rig, xy, focal, sigma));
    ExpectSameEvaluation(analytic, *autodiff,
                         {Coeffs(rig_q), Coords(rig_t), Coords(point), Coeffs(right_q)});
  }
}

TEST(ResidualJacobians, LidarPointToPlaneCostMatchesAutoDiffAtRandomPosesPointsAndPlanes) {
  Sampler sampler(41);
  for (int sample = 0; sample < kNumCases; ++sample) {
    SCOPED_TRACE("sample " + std::to_string(sample));
    const Eigen::Vector3d point_in_lidar_a = sampler.Vector(Sampler::Depth(sample));
    const Eigen::Vector3d plane_center = sampler.Vector(Sampler::Depth(sample));
    const Eigen::Vector3d plane_normal = sampler.UnitVector();
    const double sigma = sampler.Uniform(0.01, 0.2);
    // Each pose's quaternion unit or not on its own: the three in turn.
    const Eigen::Quaterniond rig_a_q = sampler.Quaternion(sample);
    const Eigen::Quaterniond rig_b_q = sampler.Quaternion(sample + 1);
    const Eigen::Quaterniond lidar_q = sampler.Quaternion(sample / 2);
    const ParameterBlocks blocks = {Coeffs(rig_a_q), Coords(sampler.Vector(10)),
                                    Coeffs(rig_b_q), Coords(sampler.Vector(10)),
                                    Coeffs(lidar_q), Coords(sampler.Vector(0.5))};

    const LidarPointToPlaneCost analytic(point_in_lidar_a, plane_center, plane_normal, sigma);
    const std::unique_ptr<ceres::CostFunction> autodiff(
        LidarPointToPlaneError::Create(point_in_lidar_a, plane_center, plane_normal, sigma));
    ExpectSameEvaluation(analytic, *autodiff, blocks);
  }
}

// A joint residual's case: a scan plane, its sigma, and the parameter
// blocks (point in world, rig_from_world, lidar_from_rig).
struct JointCase {
  Eigen::Vector3d plane_center, plane_normal;
  double sigma = 0;
  ParameterBlocks blocks;
};

JointCase SampleJointCase(Sampler* sampler, int sample) {
  JointCase c;
  c.plane_center = sampler->Vector(Sampler::Depth(sample));
  c.plane_normal = sampler->UnitVector();
  c.sigma = sampler->Uniform(0.01, 0.2);
  c.blocks = {Coords(sampler->Vector(Sampler::Depth(sample))),
              Coeffs(sampler->Quaternion(sample)), Coords(sampler->Vector(10)),
              Coeffs(sampler->Quaternion(sample / 2)), Coords(sampler->Vector(0.5))};
  return c;
}

TEST(ResidualJacobians, JointPointToPlaneCostMatchesAutoDiffAtRandomPosesPointsAndPlanes) {
  Sampler sampler(51);
  for (int sample = 0; sample < kNumCases; ++sample) {
    SCOPED_TRACE("sample " + std::to_string(sample));
    const JointCase c = SampleJointCase(&sampler, sample);
    const ParameterBlocks& blocks = c.blocks;
    const JointPointToPlaneCost analytic(c.plane_center, c.plane_normal, c.sigma);
    const std::unique_ptr<ceres::CostFunction> autodiff(
        JointPointToPlaneError::Create(c.plane_center, c.plane_normal, c.sigma));
    ExpectSameEvaluation(analytic, *autodiff, blocks);
  }
}

// The two-row form the bundle adjustment uses: row 0 is the one-row cost,
// row 1 is zero in the residual and every Jacobian block (all written).
TEST(ResidualJacobians, TwoRowJointCostIsTheOneRowCostAndAZeroRow) {
  Sampler sampler(52);
  for (int sample = 0; sample < kNumCases; ++sample) {
    SCOPED_TRACE("sample " + std::to_string(sample));
    const JointCase c = SampleJointCase(&sampler, sample);
    const ParameterBlocks& blocks = c.blocks;
    const Evaluation one =
        EvaluateCost(JointPointToPlaneCost(c.plane_center, c.plane_normal, c.sigma), blocks);
    const Evaluation two =
        EvaluateCost(TwoRowJointPointToPlaneCost(c.plane_center, c.plane_normal, c.sigma), blocks);
    ASSERT_EQ(two.residuals.size(), 2u);
    EXPECT_EQ(two.residuals[0], one.residuals[0]);
    EXPECT_EQ(two.residuals[1], 0.0);
    for (size_t i = 0; i < blocks.size(); ++i) {
      const size_t size = blocks[i].size();
      ASSERT_EQ(two.jacobians[i].size(), 2 * size);
      for (size_t k = 0; k < size; ++k) {
        EXPECT_EQ(two.jacobians[i][k], one.jacobians[i][k]) << "block " << i;
        EXPECT_EQ(two.jacobians[i][size + k], 0.0) << "block " << i;
      }
    }
    const Evaluation cost_only = EvaluateCost(
        TwoRowJointPointToPlaneCost(c.plane_center, c.plane_normal, c.sigma), blocks, {}, false);
    EXPECT_EQ(cost_only.residuals, two.residuals);
  }
}

// Ceres asks only for the Jacobians of the blocks that vary (none for a
// constant pose, none at all when it needs only the cost): every pattern of
// requested blocks gives the residuals and the requested blocks of the full
// evaluation, and writes every entry of those blocks.
void ExpectPartialEvaluationsMatchFull(const ceres::CostFunction& cost,
                                       const ParameterBlocks& blocks) {
  const Evaluation full = EvaluateCost(cost, blocks);
  const Evaluation residuals_only = EvaluateCost(cost, blocks, {}, /*with_jacobians=*/false);
  EXPECT_EQ(residuals_only.residuals, full.residuals);
  const unsigned num_patterns = 1u << blocks.size();
  for (unsigned pattern = 0; pattern < num_patterns; ++pattern) {
    SCOPED_TRACE("pattern " + std::to_string(pattern));
    std::vector<bool> wanted(blocks.size());
    for (size_t i = 0; i < blocks.size(); ++i) wanted[i] = (pattern >> i) & 1u;
    const Evaluation partial = EvaluateCost(cost, blocks, wanted);
    EXPECT_EQ(partial.residuals, full.residuals);
    for (size_t i = 0; i < blocks.size(); ++i) {
      if (wanted[i]) {
        EXPECT_EQ(partial.jacobians[i], full.jacobians[i]) << "block " << i;
      }
    }
  }
}

TEST(ResidualJacobians, EvaluatingWithSomeJacobiansNullGivesTheSameResidualsAndBlocks) {
  Sampler sampler(61);
  const Eigen::Quaterniond q = sampler.Quaternion(1);
  const Eigen::Quaterniond q2 = sampler.Quaternion(3);
  const Eigen::Vector3d t = sampler.Vector(2);
  const Eigen::Vector3d point(0.3, -0.2, 4);
  const Eigen::Vector2d xy(0.05, -0.04);
  {
    SCOPED_TRACE("ReprojectionCost");
    ExpectPartialEvaluationsMatchFull(
        ReprojectionCost(Rigid3d(q2, t), xy, 800, 1),
        {Coeffs(q), Coords(t), Coords(MatrixOf(q).inverse() * (point - t))});
  }
  {
    SCOPED_TRACE("RigCameraReprojectionCost");
    ExpectPartialEvaluationsMatchFull(
        RigCameraReprojectionCost(xy, 800, 1),
        {Coeffs(q), Coords(t), Coords(MatrixOf(q).inverse() * (point - t))});
  }
  {
    SCOPED_TRACE("RightCameraReprojectionCost");
    ExpectPartialEvaluationsMatchFull(
        RightCameraReprojectionCost(Eigen::Vector3d(0.2, 0, 0), xy, 800, 1),
        {Coeffs(q), Coords(t), Coords(MatrixOf(q).inverse() * (point - t)), Coeffs(q2)});
  }
  {
    SCOPED_TRACE("LidarPointToPlaneCost");
    ExpectPartialEvaluationsMatchFull(
        LidarPointToPlaneCost(point, sampler.Vector(3), sampler.UnitVector(), 0.05),
        {Coeffs(q), Coords(t), Coeffs(q2), Coords(sampler.Vector(2)),
         Coeffs(sampler.UnitQuaternion()), Coords(sampler.Vector(0.3))});
  }
  {
    SCOPED_TRACE("JointPointToPlaneCost");
    ExpectPartialEvaluationsMatchFull(
        JointPointToPlaneCost(sampler.Vector(3), sampler.UnitVector(), 0.05),
        {Coords(point), Coeffs(q), Coords(t), Coeffs(q2), Coords(sampler.Vector(0.3))});
  }
}

}  // namespace
}  // namespace colmap_lidar
