#include "sfm/joint_bundle_adjustment.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <stdexcept>
#include <thread>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/QR>

#include "base/parallel.h"
#include "base/rays.h"
#include "stereo_rig/residuals.h"

namespace colmap_lidar {

bool JointBundleOptions::Check(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!(camera_sigma_px > 0 && lidar_sigma_m > 0 && joint_sigma_m > 0)) {
    return fail("joint bundle adjustment: sigmas must be positive");
  }
  if (!(camera_huber_px > 0 && lidar_huber_m > 0 && joint_huber_m > 0)) {
    return fail("joint bundle adjustment: Huber scales must be positive");
  }
  if (!(max_reprojection_error_px > 0 && max_lidar_error_m > 0 && max_joint_error_m > 0)) {
    return fail("joint bundle adjustment: outlier thresholds must be positive");
  }
  if (min_point_observations < 2) {
    return fail("joint bundle adjustment: min_point_observations must be at least 2");
  }
  if (!(min_triangulation_angle_deg >= 0 && min_triangulation_angle_deg < 90)) {
    return fail("joint bundle adjustment: min_triangulation_angle_deg must be in [0, 90)");
  }
  if (max_num_iterations < 1) {
    return fail("joint bundle adjustment: max_num_iterations must be at least 1");
  }
  if (!(function_tolerance > 0 && function_tolerance < 1)) {
    return fail("joint bundle adjustment: function_tolerance must be in (0, 1)");
  }
  return true;
}

namespace {

Rigid3d CamFromRig(const JointBundleProblem& problem, bool right) {
  return right ? problem.right_from_left : Rigid3d();
}

void CheckIndices(const JointBundleProblem& problem) {
  const int n = static_cast<int>(problem.rig_from_world.size());
  auto station_ok = [n](int s) { return s >= 0 && s < n; };
  for (const BundleCameraObservation& o : problem.camera) {
    if (!station_ok(o.station) || o.point >= problem.points_in_world.size()) {
      throw std::invalid_argument("joint bundle adjustment: a camera observation refers to "
                                  "a station or point out of range");
    }
  }
  for (const LidarPlaneObservation& o : problem.lidar) {
    if (!station_ok(o.station_a) || !station_ok(o.station_b) || o.station_a == o.station_b) {
      throw std::invalid_argument("joint bundle adjustment: a LiDAR observation needs two "
                                  "different stations in range");
    }
  }
  for (const JointPlaneObservation& o : problem.joint) {
    if (!station_ok(o.station) || o.point >= problem.points_in_world.size()) {
      throw std::invalid_argument("joint bundle adjustment: a joint observation refers to "
                                  "a station or point out of range");
    }
  }
}

ResidualStats StatsOf(std::vector<double> values, double unit) {
  ResidualStats stats;
  stats.count = values.size();
  stats.histogram_edges.push_back(0);
  for (int k = 0; k <= 20; ++k) stats.histogram_edges.push_back(unit * std::pow(2.0, k / 2.0));
  stats.histogram_counts.assign(stats.histogram_edges.size(), 0);
  for (double v : values) {
    const auto above = std::upper_bound(stats.histogram_edges.begin(), stats.histogram_edges.end(),
                                        std::abs(v));
    ++stats.histogram_counts[static_cast<size_t>(above - stats.histogram_edges.begin()) - 1];
  }
  if (values.empty()) return stats;
  double sum_sq = 0;
  for (double& v : values) {
    v = std::abs(v);
    sum_sq += v * v;
  }
  stats.rms = std::sqrt(sum_sq / values.size());
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  stats.median = values[mid];
  return stats;
}

}  // namespace

std::vector<double> CameraResiduals(const JointBundleProblem& problem) {
  std::vector<double> residuals;
  residuals.reserve(problem.camera.size());
  for (const BundleCameraObservation& o : problem.camera) {
    const ReprojectionError error(CamFromRig(problem, o.right), o.xy, o.focal_px, 1.0);
    const Rigid3d& pose = problem.rig_from_world[static_cast<size_t>(o.station)];
    double r[2];
    error(pose.rotation.coeffs().data(), pose.translation.data(),
          problem.points_in_world[o.point].data(), r);
    residuals.push_back(std::hypot(r[0], r[1]));
  }
  return residuals;
}

std::vector<double> LidarResiduals(const JointBundleProblem& problem) {
  std::vector<double> residuals;
  residuals.reserve(problem.lidar.size());
  for (const LidarPlaneObservation& o : problem.lidar) {
    const LidarPointToPlaneError error(o.point_in_lidar_a, o.plane_center_in_lidar_b,
                                       o.plane_normal_in_lidar_b, 1.0);
    const Rigid3d& a = problem.rig_from_world[static_cast<size_t>(o.station_a)];
    const Rigid3d& b = problem.rig_from_world[static_cast<size_t>(o.station_b)];
    double r = 0;
    error(a.rotation.coeffs().data(), a.translation.data(), b.rotation.coeffs().data(),
          b.translation.data(), problem.lidar_from_rig.rotation.coeffs().data(),
          problem.lidar_from_rig.translation.data(), &r);
    residuals.push_back(r);
  }
  return residuals;
}

std::vector<double> JointResiduals(const JointBundleProblem& problem) {
  std::vector<double> residuals;
  residuals.reserve(problem.joint.size());
  for (const JointPlaneObservation& o : problem.joint) {
    const JointPointToPlaneError error(o.plane_center_in_lidar, o.plane_normal_in_lidar, 1.0);
    const Rigid3d& pose = problem.rig_from_world[static_cast<size_t>(o.station)];
    double r = 0;
    error(problem.points_in_world[o.point].data(), pose.rotation.coeffs().data(),
          pose.translation.data(), problem.lidar_from_rig.rotation.coeffs().data(),
          problem.lidar_from_rig.translation.data(), &r);
    residuals.push_back(r);
  }
  return residuals;
}

JointBundleStats ComputeJointBundleStats(const JointBundleProblem& problem) {
  return {StatsOf(CameraResiduals(problem), 0.05), StatsOf(LidarResiduals(problem), 0.001),
          StatsOf(JointResiduals(problem), 0.001)};
}

namespace {

// The joint bundle adjustment as a Ceres problem: every residual block of
// the problem's observations, the manifolds, the gauge. Refines the problem
// in place when solved (the right camera's rotation through its own copy).
class CeresBundle {
 public:
  CeresBundle(JointBundleProblem* problem, const JointBundleOptions& options)
      : problem_(problem),
        camera_loss_(options.camera_huber_px / options.camera_sigma_px),
        lidar_loss_(options.lidar_huber_m / options.lidar_sigma_m),
        joint_loss_(options.joint_huber_m / options.joint_sigma_m),
        ceres_problem_(ProblemOptions()),
        right_center_in_rig_(problem->right_from_left.Inverse().translation),
        right_rotation_(problem->right_from_left.rotation) {
    CheckIndices(*problem);
    for (const BundleCameraObservation& o : problem->camera) points_.insert(o.point);
    Rigid3d& lidar = problem->lidar_from_rig;
    // The LiDAR takes part when it has a residual; only then is the right
    // camera's rotation refined (without a metric depth its turn about the
    // vertical is all but a change of scale).
    lidar_used_ =
        (options.use_lidar && !problem->lidar.empty()) ||
        (options.use_joint && std::any_of(problem->joint.begin(), problem->joint.end(),
                                          [this](const JointPlaneObservation& o) {
                                            return points_.count(o.point) > 0;
                                          }));
    refine_right_ = options.refine_right_from_left_rotation && lidar_used_ &&
                    std::any_of(problem->camera.begin(), problem->camera.end(),
                                [](const BundleCameraObservation& o) { return o.right; });
    for (const BundleCameraObservation& o : problem->camera) {
      Rigid3d& pose = problem->rig_from_world[static_cast<size_t>(o.station)];
      if (o.right && refine_right_) {
        camera_blocks_.push_back(ceres_problem_.AddResidualBlock(
            new RightCameraReprojectionCost(right_center_in_rig_, o.xy, o.focal_px,
                                            options.camera_sigma_px),
            &camera_loss_, pose.rotation.coeffs().data(), pose.translation.data(),
            problem->points_in_world[o.point].data(), right_rotation_.coeffs().data()));
      } else if (!o.right) {
        // The rig's frame is the left camera's.
        camera_blocks_.push_back(ceres_problem_.AddResidualBlock(
            new RigCameraReprojectionCost(o.xy, o.focal_px, options.camera_sigma_px),
            &camera_loss_, pose.rotation.coeffs().data(), pose.translation.data(),
            problem->points_in_world[o.point].data()));
      } else {
        camera_blocks_.push_back(ceres_problem_.AddResidualBlock(
            new ReprojectionCost(CamFromRig(*problem, o.right), o.xy, o.focal_px,
                                 options.camera_sigma_px),
            &camera_loss_, pose.rotation.coeffs().data(), pose.translation.data(),
            problem->points_in_world[o.point].data()));
      }
      stations_.insert(o.station);
    }
    if (options.use_lidar) {
      for (const LidarPlaneObservation& o : problem->lidar) {
        Rigid3d& a = problem->rig_from_world[static_cast<size_t>(o.station_a)];
        Rigid3d& b = problem->rig_from_world[static_cast<size_t>(o.station_b)];
        lidar_blocks_.push_back(ceres_problem_.AddResidualBlock(
            new LidarPointToPlaneCost(o.point_in_lidar_a, o.plane_center_in_lidar_b,
                                      o.plane_normal_in_lidar_b, options.lidar_sigma_m),
            &lidar_loss_, a.rotation.coeffs().data(), a.translation.data(),
            b.rotation.coeffs().data(), b.translation.data(), lidar.rotation.coeffs().data(),
            lidar.translation.data()));
        lidar_block_stations_.emplace_back(o.station_a, o.station_b);
        stations_.insert(o.station_a);
        stations_.insert(o.station_b);
      }
    }
    if (options.use_joint) {
      for (const JointPlaneObservation& o : problem->joint) {
        // A point no camera sees would be held by its planes alone.
        if (points_.count(o.point) == 0) continue;
        Rigid3d& pose = problem->rig_from_world[static_cast<size_t>(o.station)];
        joint_blocks_.push_back(ceres_problem_.AddResidualBlock(
            new TwoRowJointPointToPlaneCost(o.plane_center_in_lidar, o.plane_normal_in_lidar,
                                            options.joint_sigma_m),
            &joint_loss_, problem->points_in_world[o.point].data(),
            pose.rotation.coeffs().data(), pose.translation.data(),
            lidar.rotation.coeffs().data(), lidar.translation.data()));
        joint_block_stations_.push_back(o.station);
        stations_.insert(o.station);
      }
    }
    if (stations_.count(problem->fixed_station) == 0) {
      throw std::invalid_argument("joint bundle adjustment: the fixed station " +
                                  std::to_string(problem->fixed_station) +
                                  " has no observation");
    }
    for (int station : stations_) {
      Rigid3d& pose = problem->rig_from_world[static_cast<size_t>(station)];
      ceres_problem_.SetManifold(pose.rotation.coeffs().data(),
                                 new ceres::EigenQuaternionManifold());
    }
    Rigid3d& fixed = problem->rig_from_world[static_cast<size_t>(problem->fixed_station)];
    ceres_problem_.SetParameterBlockConstant(fixed.rotation.coeffs().data());
    ceres_problem_.SetParameterBlockConstant(fixed.translation.data());
    if (lidar_used_) {
      ceres_problem_.SetManifold(lidar.rotation.coeffs().data(),
                                 new ceres::EigenQuaternionManifold());
      if (!options.refine_lidar_from_rig) {
        ceres_problem_.SetParameterBlockConstant(lidar.rotation.coeffs().data());
        ceres_problem_.SetParameterBlockConstant(lidar.translation.data());
      }
    }
    if (refine_right_) {
      ceres_problem_.SetManifold(right_rotation_.coeffs().data(),
                                 new ceres::EigenQuaternionManifold());
    }
  }

  ceres::Problem& ceres_problem() { return ceres_problem_; }
  bool lidar_used() const { return lidar_used_; }
  bool refine_right() const { return refine_right_; }
  const std::set<int>& stations() const { return stations_; }
  const std::set<size_t>& points() const { return points_; }
  double* right_rotation() { return right_rotation_.coeffs().data(); }
  // The residual blocks of each kind, in the order they were added.
  const std::vector<ceres::ResidualBlockId>& camera_blocks() const { return camera_blocks_; }
  const std::vector<ceres::ResidualBlockId>& lidar_blocks() const { return lidar_blocks_; }
  const std::vector<ceres::ResidualBlockId>& joint_blocks() const { return joint_blocks_; }
  // The scans of each LiDAR-LiDAR block (a, b) and of each joint block.
  const std::vector<std::pair<int, int>>& lidar_block_stations() const {
    return lidar_block_stations_;
  }
  const std::vector<int>& joint_block_stations() const { return joint_block_stations_; }

  // After a solve: unit quaternions, the right camera back into the problem.
  void WriteBack() {
    for (int station : stations_) {
      problem_->rig_from_world[static_cast<size_t>(station)].rotation.normalize();
    }
    problem_->lidar_from_rig.rotation.normalize();
    if (refine_right_) {
      right_rotation_.normalize();
      problem_->right_from_left =
          Rigid3d(right_rotation_, -(right_rotation_ * right_center_in_rig_));
    }
  }

 private:
  static ceres::Problem::Options ProblemOptions() {
    ceres::Problem::Options options;
    // One Huber loss per kind of residual, shared by its blocks; they
    // outlive the problem. The residual blocks take the analytic cost
    // functions of stereo_rig/residuals.h; the problem owns those.
    options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    return options;
  }

  JointBundleProblem* problem_;
  // Huber on the whitened residual: the scale in sigmas.
  ceres::HuberLoss camera_loss_, lidar_loss_, joint_loss_;
  ceres::Problem ceres_problem_;
  Eigen::Vector3d right_center_in_rig_;
  Eigen::Quaterniond right_rotation_;
  std::set<int> stations_;
  std::set<size_t> points_;
  std::vector<ceres::ResidualBlockId> camera_blocks_, lidar_blocks_, joint_blocks_;
  std::vector<std::pair<int, int>> lidar_block_stations_;
  std::vector<int> joint_block_stations_;
  bool lidar_used_ = false, refine_right_ = false;
};

// e(lidar_from_rig) = [rotation vector of R R_given^T; t - t_given], whitened
// and projected: residual = rows * e (rows: 6 columns). The prior of the
// extrinsic and the hold of its unobserved directions.
struct ExtrinsicPriorError {
  ExtrinsicPriorError(const Rigid3d& given, Eigen::MatrixXd rows)
      : given_rotation(given.rotation), given_translation(given.translation),
        rows(std::move(rows)) {}
  template <typename T>
  bool operator()(T const* const* parameters, T* residuals) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(parameters[0]);
    const T* translation = parameters[1];
    const Eigen::Quaternion<T> dq = q * given_rotation.inverse().cast<T>();
    const T wxyz[4] = {dq.w(), dq.x(), dq.y(), dq.z()};
    Eigen::Matrix<T, 6, 1> e;
    ceres::QuaternionToAngleAxis(wxyz, e.data());
    for (int k = 0; k < 3; ++k) e[3 + k] = translation[k] - T(given_translation[k]);
    for (int r = 0; r < rows.rows(); ++r) {
      residuals[r] = T(0);
      for (int c = 0; c < 6; ++c) residuals[r] += T(rows(r, c)) * e[c];
    }
    return true;
  }
  Eigen::Quaterniond given_rotation;
  Eigen::Vector3d given_translation;
  Eigen::MatrixXd rows;
};

// The whitening of a 6x6 information matrix P (P = W^T W, W = P^(1/2)).
Eigen::Matrix<double, 6, 6> SqrtOf(const Matrix6d& p) {
  Eigen::SelfAdjointEigenSolver<Matrix6d> eigen(p);
  return eigen.eigenvectors() *
         eigen.eigenvalues().cwiseMax(0).cwiseSqrt().asDiagonal() *
         eigen.eigenvectors().transpose();
}

}  // namespace

Matrix6d ExtrinsicPrior::Information() const {
  if (covariance) return covariance->inverse();
  const double r = sigma_rotation_deg * M_PI / 180, t = sigma_translation_m;
  Matrix6d information = Matrix6d::Zero();
  information.diagonal() << 1 / (r * r), 1 / (r * r), 1 / (r * r), 1 / (t * t), 1 / (t * t),
      1 / (t * t);
  return information;
}

bool ExtrinsicPrior::Check(std::string* error) const {
  if (covariance) {
    if (!IsSymmetricPositiveDefinite(*covariance)) {
      if (error) *error = "the extrinsic's covariance must be symmetric positive definite";
      return false;
    }
    return true;
  }
  if (!(sigma_rotation_deg > 0 && sigma_translation_m > 0) ||
      !std::isfinite(sigma_rotation_deg) || !std::isfinite(sigma_translation_m)) {
    if (error) *error = "the extrinsic's sigmas must be positive";
    return false;
  }
  return true;
}

namespace {

// Adds the normal equations (J^T J, J^T r) of the Jacobian's rows
// [row_begin, row_end) over the columns after the points' to `reduced` and
// `gradient`, the points eliminated (each point's 3x3 block, Schur
// complement).
void AddWithPointsEliminated(const ceres::CRSMatrix& jacobian, const std::vector<double>& residuals,
                             int row_begin, int row_end, int num_point_columns,
                             Eigen::MatrixXd* reduced, Eigen::VectorXd* gradient) {
  const int num_points = num_point_columns / 3;
  std::vector<std::vector<int>> rows_of_point(static_cast<size_t>(num_points));
  for (int row = row_begin; row < row_end; ++row) {
    int point = -1;
    for (int k = jacobian.rows[row]; k < jacobian.rows[row + 1]; ++k) {
      const int col = jacobian.cols[k];
      if (col < num_point_columns) {
        point = col / 3;
        continue;
      }
      (*gradient)(col - num_point_columns) += jacobian.values[k] * residuals[static_cast<size_t>(row)];
      for (int k2 = jacobian.rows[row]; k2 < jacobian.rows[row + 1]; ++k2) {
        const int col2 = jacobian.cols[k2];
        if (col2 < num_point_columns) continue;
        (*reduced)(col - num_point_columns, col2 - num_point_columns) +=
            jacobian.values[k] * jacobian.values[k2];
      }
    }
    if (point >= 0) rows_of_point[static_cast<size_t>(point)].push_back(row);
  }
  for (const std::vector<int>& rows : rows_of_point) {
    if (rows.empty()) continue;
    Eigen::Matrix3d hpp = Eigen::Matrix3d::Zero();
    Eigen::Vector3d gp = Eigen::Vector3d::Zero();
    std::map<int, Eigen::Vector3d> hpc;  // other column -> its 3 entries
    for (int row : rows) {
      Eigen::Vector3d point_part = Eigen::Vector3d::Zero();
      for (int k = jacobian.rows[row]; k < jacobian.rows[row + 1]; ++k) {
        const int col = jacobian.cols[k];
        if (col < num_point_columns) point_part[col % 3] = jacobian.values[k];
      }
      hpp += point_part * point_part.transpose();
      gp += point_part * residuals[static_cast<size_t>(row)];
      for (int k = jacobian.rows[row]; k < jacobian.rows[row + 1]; ++k) {
        const int col = jacobian.cols[k];
        if (col < num_point_columns) continue;
        auto [it, inserted] = hpc.try_emplace(col - num_point_columns, Eigen::Vector3d::Zero());
        it->second += point_part * jacobian.values[k];
      }
    }
    const Eigen::Matrix3d hpp_inverse = (hpp + 1e-12 * Eigen::Matrix3d::Identity()).inverse();
    const Eigen::Vector3d wg = hpp_inverse * gp;
    for (const auto& [a, va] : hpc) {
      const Eigen::Vector3d wa = hpp_inverse * va;
      (*gradient)(a) -= va.dot(wg);
      for (const auto& [b, vb] : hpc) (*reduced)(a, b) -= wa.dot(vb);
    }
  }
}

// The extrinsic's marginal information and gradient over e from the normal
// equations over the poses, the right camera and the extrinsic (its
// columns the last six: rotation in the quaternion manifold's tangent, half
// the rotation vector; then translation), the others eliminated.
ExtrinsicMarginal MarginalOfExtrinsic(const Eigen::MatrixXd& reduced, const Eigen::VectorXd& gradient) {
  const Eigen::Index o = reduced.rows() - 6;
  Matrix6d tangent = reduced.bottomRightCorner(6, 6);
  Vector6d tangent_gradient = gradient.tail(6);
  if (o > 0) {
    const Eigen::MatrixXd soo =
        reduced.topLeftCorner(o, o) + 1e-9 * Eigen::MatrixXd::Identity(o, o);
    Eigen::MatrixXd right(o, 7);
    right.leftCols(6) = reduced.topRightCorner(o, 6);
    right.col(6) = gradient.head(o);
    const Eigen::MatrixXd solved = Eigen::LDLT<Eigen::MatrixXd>(soo).solve(right);
    tangent -= right.leftCols(6).transpose() * solved.leftCols(6);
    tangent_gradient -= right.leftCols(6).transpose() * solved.col(6);
  }
  // Tangent rotation delta = e_rot / 2.
  Matrix6d to_e = Matrix6d::Identity();
  to_e.diagonal().head<3>().setConstant(0.5);
  ExtrinsicMarginal marginal;
  marginal.information = to_e * (0.5 * (tangent + tangent.transpose())) * to_e;
  marginal.gradient = to_e * tangent_gradient;
  return marginal;
}

// An orthonormal basis of the complement of the span of `columns` (n x k,
// independent columns): n x (n - k); the identity when k = 0.
Eigen::MatrixXd OrthonormalComplement(const Eigen::MatrixXd& columns) {
  const Eigen::Index n = columns.rows(), k = columns.cols();
  if (k == 0) return Eigen::MatrixXd::Identity(n, n);
  const Eigen::MatrixXd q = Eigen::HouseholderQR<Eigen::MatrixXd>(columns).householderQ();
  return q.rightCols(n - k);
}

int NumRows(const ceres::Problem& problem, const std::vector<ceres::ResidualBlockId>& blocks) {
  int rows = 0;
  for (ceres::ResidualBlockId id : blocks) {
    rows += problem.GetCostFunctionForResidualBlock(id)->num_residuals();
  }
  return rows;
}

}  // namespace

ExtrinsicObservability EstimateExtrinsicObservability(const JointBundleProblem& problem,
                                                      const JointBundleOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  ExtrinsicObservability result;
  JointBundleProblem copy = problem;
  JointBundleOptions free = options;
  free.refine_lidar_from_rig = true;
  CeresBundle bundle(&copy, free);
  if (!bundle.lidar_used()) return result;
  // The Jacobian of every residual over the free blocks: the points first,
  // then the poses, the right camera, the extrinsic.
  std::vector<double*> blocks;
  for (size_t p : bundle.points()) blocks.push_back(copy.points_in_world[p].data());
  const int num_point_columns = 3 * static_cast<int>(blocks.size());
  for (int station : bundle.stations()) {
    if (station == copy.fixed_station) continue;
    Rigid3d& pose = copy.rig_from_world[static_cast<size_t>(station)];
    blocks.push_back(pose.rotation.coeffs().data());
    blocks.push_back(pose.translation.data());
  }
  if (bundle.refine_right()) blocks.push_back(bundle.right_rotation());
  blocks.push_back(copy.lidar_from_rig.rotation.coeffs().data());
  blocks.push_back(copy.lidar_from_rig.translation.data());
  const Eigen::Index m =
      3 * static_cast<Eigen::Index>(blocks.size() - bundle.points().size());  // 3 columns each
  if (m > 6 * 400 + 9) {
    result.reason = "more than 400 stations: not estimated";
    return result;
  }
  ceres::Problem::EvaluateOptions evaluate;
  evaluate.parameter_blocks = blocks;
  // The rows: the camera's, the joint ones, the LiDAR-LiDAR ones.
  evaluate.residual_blocks = bundle.camera_blocks();
  const ceres::Problem& ceres_problem = bundle.ceres_problem();
  const int camera_end = NumRows(ceres_problem, bundle.camera_blocks());
  const int joint_end = camera_end + NumRows(ceres_problem, bundle.joint_blocks());
  evaluate.residual_blocks.insert(evaluate.residual_blocks.end(), bundle.joint_blocks().begin(),
                                  bundle.joint_blocks().end());
  evaluate.residual_blocks.insert(evaluate.residual_blocks.end(), bundle.lidar_blocks().begin(),
                                  bundle.lidar_blocks().end());
  // The geometry's information (the sigmas', not the Huber weights of
  // residuals that are large because the state is not yet adjusted).
  evaluate.apply_loss_function = false;
  evaluate.num_threads = EffectiveNumThreads(options.num_threads);
  ceres::CRSMatrix jacobian;
  std::vector<double> residuals;
  bundle.ceres_problem().Evaluate(evaluate, nullptr, &residuals, nullptr, &jacobian);
  const int lidar_end = jacobian.num_rows;

  // The LiDAR-LiDAR rows (they hold no point), then the camera and joint
  // rows with the points eliminated: every residual together, and, when
  // both kinds of LiDAR residual take part, each kind with the camera's.
  Eigen::MatrixXd lidar_rows = Eigen::MatrixXd::Zero(m, m);
  Eigen::VectorXd lidar_gradient = Eigen::VectorXd::Zero(m);
  AddWithPointsEliminated(jacobian, residuals, joint_end, lidar_end, num_point_columns,
                          &lidar_rows, &lidar_gradient);
  Eigen::MatrixXd reduced = Eigen::MatrixXd::Zero(m, m);
  Eigen::VectorXd gradient = Eigen::VectorXd::Zero(m);
  AddWithPointsEliminated(jacobian, residuals, 0, joint_end, num_point_columns, &reduced,
                          &gradient);
  const bool both_kinds = joint_end > camera_end && lidar_end > joint_end;
  if (both_kinds) result.with_joint_only = MarginalOfExtrinsic(reduced, gradient);
  reduced += lidar_rows;
  gradient += lidar_gradient;
  const ExtrinsicMarginal all = MarginalOfExtrinsic(reduced, gradient);
  result.data_information = all.information;
  result.data_gradient = all.gradient;
  if (both_kinds) {
    reduced.resize(0, 0);  // its memory back before the next one
    AddWithPointsEliminated(jacobian, residuals, 0, camera_end, num_point_columns, &lidar_rows,
                            &lidar_gradient);
    result.with_lidar_only = MarginalOfExtrinsic(lidar_rows, lidar_gradient);
  }
  lidar_rows.resize(0, 0);
  reduced.resize(0, 0);
  // The two halves of the stations with LiDAR residuals.
  std::set<int> scanned(bundle.joint_block_stations().begin(), bundle.joint_block_stations().end());
  for (const auto& [a, b] : bundle.lidar_block_stations()) {
    scanned.insert(a);
    scanned.insert(b);
  }
  if (scanned.size() >= 4) {
    const int split = *std::next(scanned.begin(), static_cast<long>(scanned.size() / 2));
    result.split_station = split;
    for (int half = 0; half < 2; ++half) {
      auto in_half = [&](int station) { return (station >= split) == (half == 1); };
      evaluate.residual_blocks = bundle.camera_blocks();
      for (size_t k = 0; k < bundle.joint_blocks().size(); ++k) {
        if (in_half(bundle.joint_block_stations()[k])) {
          evaluate.residual_blocks.push_back(bundle.joint_blocks()[k]);
        }
      }
      for (size_t k = 0; k < bundle.lidar_blocks().size(); ++k) {
        const auto& [a, b] = bundle.lidar_block_stations()[k];
        if (in_half(a) && in_half(b)) evaluate.residual_blocks.push_back(bundle.lidar_blocks()[k]);
      }
      ceres::CRSMatrix half_jacobian;
      std::vector<double> half_residuals;
      bundle.ceres_problem().Evaluate(evaluate, nullptr, &half_residuals, nullptr, &half_jacobian);
      Eigen::MatrixXd half_reduced = Eigen::MatrixXd::Zero(m, m);
      Eigen::VectorXd half_gradient = Eigen::VectorXd::Zero(m);
      AddWithPointsEliminated(half_jacobian, half_residuals, 0, half_jacobian.num_rows,
                              num_point_columns, &half_reduced, &half_gradient);
      (half == 0 ? result.with_first_half : result.with_second_half) =
          MarginalOfExtrinsic(half_reduced, half_gradient);
    }
  }
  result.estimated = true;
  return result;
}

Vector6d ExtrinsicOffset(const Rigid3d& x, const Rigid3d& given) {
  Vector6d e;
  e.head<3>() = RotationVectorFromQuaternion(x.rotation * given.rotation.inverse());
  e.tail<3>() = x.translation - given.translation;
  return e;
}

Rigid3d ExtrinsicFromOffset(const Vector6d& e, const Rigid3d& given) {
  return Rigid3d((QuaternionFromRotationVector(e.head<3>()) * given.rotation).normalized(),
                 given.translation + e.tail<3>());
}

namespace {

// An orthonormal basis of the refined subspace (observed_whitened): 6 x r.
Eigen::MatrixXd RefinedBasis(const ExtrinsicObservability& o) {
  const Eigen::Index r = static_cast<Eigen::Index>(o.observed_whitened.size());
  Eigen::MatrixXd raw(6, r);
  for (Eigen::Index k = 0; k < r; ++k) raw.col(k) = o.observed_whitened[static_cast<size_t>(k)];
  return Eigen::HouseholderQR<Eigen::MatrixXd>(raw).householderQ() * Eigen::MatrixXd::Identity(6, r);
}

// The Gauss-Newton estimate of e' on the orthonormal columns q (whitened;
// the rest as it is) from the state with the prior, whose information is
// the identity there: e = q^T s - C q^T (g + s), C = (q^T (I + 1) q)^-1,
// with the whitened information I and gradient g of the residuals taken.
struct SubspaceEstimate {
  Eigen::MatrixXd covariance;
  Eigen::VectorXd e;
};
SubspaceEstimate EstimateOnSubspace(const Eigen::MatrixXd& q, const Matrix6d& information,
                                    const Vector6d& gradient, const Vector6d& state) {
  SubspaceEstimate result;
  result.covariance = (q.transpose() * (information + Matrix6d::Identity()) * q).inverse();
  result.e = q.transpose() * state - result.covariance * (q.transpose() * (gradient + state));
  return result;
}

}  // namespace

std::vector<ExtrinsicCrossCheck> CrossCheckExtrinsic(const ExtrinsicObservability& observability,
                                                     const Vector6d& offset,
                                                     double significant_sigmas,
                                                     double min_change_ratio) {
  std::vector<ExtrinsicCrossCheck> checks;
  const ExtrinsicObservability& o = observability;
  if (!o.estimated || !o.with_lidar_only || !o.with_joint_only || o.observed_whitened.empty()) {
    return checks;
  }
  // In the prior's whitened coordinates e' = W e, where the prior has unit
  // information and the gradient e' at the state: the information and the
  // gradient of every residual and of each kind with the camera's.
  const Matrix6d w_inverse = o.whitening.inverse();
  struct Kind {
    Matrix6d information;
    Vector6d gradient;
  };
  auto whiten = [&](const Matrix6d& information, const Vector6d& gradient) {
    return Kind{w_inverse.transpose() * information * w_inverse, w_inverse.transpose() * gradient};
  };
  std::array<Kind, 3> kinds = {whiten(o.data_information, o.data_gradient),
                               whiten(o.with_lidar_only->information, o.with_lidar_only->gradient),
                               whiten(o.with_joint_only->information, o.with_joint_only->gradient)};
  Vector6d state = o.whitening * offset;
  // An orthonormal basis q of the refined subspace; each kind's estimate
  // of e' on it with the prior, and its covariance.
  Eigen::MatrixXd q = RefinedBasis(o);
  auto estimate = [&](const Kind& kind) {
    return EstimateOnSubspace(q, kind.information, kind.gradient, state);
  };
  // Greedily, the direction along which the kinds disagree most in their
  // sigmas (S^-1 d for their difference d and its covariance S), then the
  // same in what is left.
  // The change of e' the residuals together make (its norm).
  const double change_norm = estimate(kinds[0]).e.norm();
  while (q.cols() > 0) {
    const SubspaceEstimate all = estimate(kinds[0]), lidar = estimate(kinds[1]),
                           joint = estimate(kinds[2]);
    const Eigen::VectorXd d = lidar.e - joint.e;
    const Eigen::MatrixXd covariance = lidar.covariance + joint.covariance;
    Eigen::VectorXd u = covariance.ldlt().solve(d);
    if (!(u.norm() > 0)) break;
    u.normalize();
    ExtrinsicCrossCheck check;
    check.direction_whitened = q * u;
    check.direction = (w_inverse * check.direction_whitened).normalized();
    check.change = u.dot(all.e);
    check.with_lidar_only = u.dot(lidar.e);
    check.with_joint_only = u.dot(joint.e);
    check.sigma = std::sqrt(u.dot(covariance * u));
    check.sigma_lidar_only = std::sqrt(u.dot(lidar.covariance * u));
    check.sigma_joint_only = std::sqrt(u.dot(joint.covariance * u));
    // The most significant disagreement left is within the noise: the
    // kinds agree in the rest.
    if (std::abs(check.with_lidar_only - check.with_joint_only) <= significant_sigmas * check.sigma) {
      checks.push_back(check);
      break;
    }
    // They disagree. The calibration stands where a kind alone finds it
    // within its noise, or where it lies between the two: then the move is
    // one kind's error. Where both put it away on the same side, it does
    // not stand, whatever their disagreement.
    check.supported =
        !(std::abs(check.with_lidar_only) <= significant_sigmas * check.sigma_lidar_only ||
          std::abs(check.with_joint_only) <= significant_sigmas * check.sigma_joint_only ||
          check.with_lidar_only * check.with_joint_only < 0);
    checks.push_back(check);
    // The next one in the rest: q without u; an unsupported direction held
    // at the given value (the state moved there along it, the gradients
    // with it).
    if (!check.supported) {
      const Vector6d v = check.direction_whitened;
      const Vector6d shift = -v.dot(state) * v;
      state += shift;
      for (Kind& kind : kinds) kind.gradient += kind.information * shift;
    }
    q = (q * OrthonormalComplement(u)).eval();
  }
  // A calibration clearly wrong: the change the residuals make is
  // min_change_ratio times the largest disagreement or more (from 2
  // degrees off the kinds still disagree by a few tenths of a degree, more
  // than their formal sigmas say); every direction stands.
  double disagreement = 0;
  for (const ExtrinsicCrossCheck& check : checks) {
    if (check.supported) continue;
    disagreement =
        std::max(disagreement, std::abs(check.with_lidar_only - check.with_joint_only));
  }
  if (disagreement > 0 && change_norm >= min_change_ratio * disagreement) {
    for (ExtrinsicCrossCheck& check : checks) check.supported = true;
  }
  return checks;
}

ExtrinsicHalvesComparison CompareExtrinsicHalves(const ExtrinsicObservability& observability,
                                                 const Vector6d& offset) {
  ExtrinsicHalvesComparison result;
  const ExtrinsicObservability& o = observability;
  if (!o.estimated || !o.with_first_half || !o.with_second_half || o.observed_whitened.empty()) {
    return result;
  }
  const Matrix6d w_inverse = o.whitening.inverse();
  // An orthonormal basis b of the refined subspace, whitened.
  const Eigen::MatrixXd b = RefinedBasis(o);
  const Eigen::Index r = b.cols();
  const Vector6d state = o.whitening * offset;
  // Each half's estimate on b (the rest as it is), as a whole vector of e';
  // under independent noise of the half its covariance is
  // C b^T I_half b C.
  struct Estimate {
    Vector6d e;
    Eigen::MatrixXd covariance, noise;
  };
  auto estimate = [&](const ExtrinsicMarginal& half) {
    const Matrix6d information = w_inverse.transpose() * half.information * w_inverse;
    const SubspaceEstimate on_b =
        EstimateOnSubspace(b, information, w_inverse.transpose() * half.gradient, state);
    Estimate result;
    result.covariance = on_b.covariance;
    result.e = state + b * (on_b.e - b.transpose() * state);
    result.noise = on_b.covariance * (b.transpose() * information * b) * on_b.covariance;
    return result;
  };
  const Estimate first = estimate(*o.with_first_half), second = estimate(*o.with_second_half);
  const Estimate all = estimate(ExtrinsicMarginal{o.data_information, o.data_gradient});
  // Their difference's chi-square over the directions where it has noise
  // (a direction one half does not see has none: it is the prior there).
  const Eigen::VectorXd difference = b.transpose() * (first.e - second.e);
  const Eigen::MatrixXd noise = first.noise + second.noise;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(0.5 * (noise + noise.transpose()));
  const Eigen::VectorXd along = eigen.eigenvectors().transpose() * difference;
  for (Eigen::Index k = 0; k < r; ++k) {
    if (!(eigen.eigenvalues()[k] > 1e-6 * eigen.eigenvalues().maxCoeff())) continue;
    result.chi_square += along[k] * along[k] / eigen.eigenvalues()[k];
    ++result.num_directions;
  }
  result.split_station = o.split_station;
  result.compared = result.num_directions > 0 && std::isfinite(result.chi_square);
  // Along the change the whole data make.
  result.change = all.e.norm();
  if (result.change > 0) {
    const Vector6d u = all.e / result.change;
    result.direction = (w_inverse * u).normalized();
    const Eigen::VectorXd along = b.transpose() * u;
    result.first = u.dot(first.e);
    result.second = u.dot(second.e);
    result.sigma_first = std::sqrt(along.dot(first.covariance * along));
    result.sigma_second = std::sqrt(along.dot(second.covariance * along));
  }
  return result;
}

void DecideObservedDirections(const Matrix6d& prior_information, double min_information_ratio,
                              ExtrinsicObservability* observability,
                              const std::vector<Vector6d>& distrusted) {
  // In the prior's whitened coordinates e' = W e the prior has unit
  // information; a direction is observed where the data's information
  // along it is at least min_information_ratio times the prior's.
  const Matrix6d w = SqrtOf(prior_information);
  const Matrix6d w_inverse = w.inverse();
  const Matrix6d whitened = w_inverse.transpose() * observability->data_information * w_inverse;
  observability->held.clear();
  observability->observed_whitened.clear();
  observability->whitening = w;
  std::vector<Eigen::Matrix<double, 1, 6>> rows;
  auto hold = [&](const Vector6d& v) {
    // The held combination v^T W e = 0, and its direction in e.
    rows.push_back(v.transpose() * w);
    observability->held.push_back((w_inverse * v).normalized());
  };
  // An orthonormal basis of the distrusted directions' span (those nearly
  // in the span of the ones before add nothing), held; then the data's
  // eigen-directions in the rest.
  Eigen::Matrix<double, 6, Eigen::Dynamic> basis(6, 0);
  for (const Vector6d& u : distrusted) {
    Vector6d v = u - basis * (basis.transpose() * u);
    if (v.norm() < 0.5 * u.norm()) continue;
    v -= basis * (basis.transpose() * v);  // once more, for round-off
    v.normalize();
    basis.conservativeResize(Eigen::NoChange, basis.cols() + 1);
    basis.col(basis.cols() - 1) = v;
    hold(v);
  }
  const Eigen::Index free = 6 - basis.cols();
  const Eigen::MatrixXd rest = OrthonormalComplement(basis);
  const Eigen::MatrixXd restricted = rest.transpose() * whitened * rest;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(0.5 * (restricted + restricted.transpose()));
  for (Eigen::Index k = 0; k < free; ++k) {
    const Vector6d v = rest * eigen.eigenvectors().col(k);
    // Not estimated (too many stations): every direction refined, against
    // the prior and the pull test, as before the estimate existed.
    if (!observability->estimated || eigen.eigenvalues()[k] >= min_information_ratio) {
      observability->observed_whitened.push_back(v);
    } else {
      hold(v);
    }
  }
  observability->held_rows = Eigen::MatrixXd(static_cast<Eigen::Index>(rows.size()), 6);
  for (size_t r = 0; r < rows.size(); ++r) observability->held_rows.row(static_cast<Eigen::Index>(r)) = rows[r];
  // What is known after the adjustment: the data and the prior, the held
  // directions fixed.
  Matrix6d information = observability->data_information + prior_information;
  for (size_t r = 0; r < rows.size(); ++r) {
    information += 1e12 * rows[r].transpose() * rows[r];
  }
  observability->covariance = information.inverse();
  for (int k = 0; k < 6; ++k) {
    const double sigma = std::sqrt(std::max(0.0, observability->covariance(k, k)));
    observability->sigma[k] = k < 3 ? sigma * 180 / M_PI : sigma;
  }
}

std::string DescribeExtrinsicDirection(const Vector6d& direction) {
  const double rotation = direction.head<3>().norm(), translation = direction.tail<3>().norm();
  std::string text;
  auto part = [&text](const char* kind, const Eigen::Vector3d& v) {
    const Eigen::Vector3d u = v.normalized();
    int axis = 0;
    u.cwiseAbs().maxCoeff(&axis);
    if (std::abs(u[axis]) > 0.95) {  // along one axis
      if (!text.empty()) text += " with ";
      text += std::string(kind) + (u[axis] < 0 ? "-" : "") + "xyz"[axis];
      return;
    }
    std::string terms;
    for (int k = 0; k < 3; ++k) {
      if (std::abs(u[k]) < 0.2) continue;
      char term[32];
      std::snprintf(term, sizeof(term), "%s%s%.2f %c", terms.empty() ? "" : " ",
                    terms.empty() ? "" : (u[k] < 0 ? "- " : "+ "),
                    terms.empty() ? u[k] : std::abs(u[k]), "xyz"[k]);
      terms += term;
    }
    if (!text.empty()) text += " with ";
    text += std::string(kind) + terms;
  };
  if (rotation >= 0.2) part("rotation about ", direction.head<3>());
  if (translation >= 0.2) part("translation along ", direction.tail<3>());
  return text;
}

JointBundleSummary SolveJointBundle(JointBundleProblem* problem,
                                    const JointBundleOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  if (problem->extrinsic_prior && !problem->extrinsic_prior->Check(&error)) {
    throw std::invalid_argument("joint bundle adjustment: " + error);
  }
  CeresBundle bundle(problem, options);
  ceres::Problem& ceres_problem = bundle.ceres_problem();
  Rigid3d& lidar = problem->lidar_from_rig;
  // The prior of the extrinsic and the hold of the directions the data do
  // not observe, where it is refined.
  if (bundle.lidar_used() && options.refine_lidar_from_rig && problem->extrinsic_prior) {
    const ExtrinsicPrior& prior = *problem->extrinsic_prior;
    Eigen::MatrixXd rows = SqrtOf(prior.Information());
    if (problem->extrinsic_held_rows.rows() > 0) {
      Eigen::MatrixXd both(6 + problem->extrinsic_held_rows.rows(), 6);
      both << rows, 1e8 * problem->extrinsic_held_rows;
      rows = both;
    }
    auto* cost = new ceres::DynamicAutoDiffCostFunction<ExtrinsicPriorError>(
        new ExtrinsicPriorError(prior.lidar_from_rig, rows));
    cost->AddParameterBlock(4);
    cost->AddParameterBlock(3);
    cost->SetNumResiduals(static_cast<int>(rows.rows()));
    ceres_problem.AddResidualBlock(cost, nullptr, lidar.rotation.coeffs().data(),
                                   lidar.translation.data());
  }

  ceres::Solver::Options solver_options;
  // Points are eliminated (Schur); the reduced system over the poses is
  // small and dense up to a few hundred stations.
  solver_options.linear_solver_type =
      bundle.stations().size() <= 200 ? ceres::DENSE_SCHUR : ceres::SPARSE_SCHUR;
  solver_options.max_num_iterations = options.max_num_iterations;
  solver_options.num_threads = EffectiveNumThreads(options.num_threads);
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.gradient_tolerance = 1e-12;
  solver_options.parameter_tolerance = 1e-10;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &ceres_problem, &summary);
  bundle.WriteBack();
  JointBundleSummary result;
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;
  result.num_iterations = static_cast<int>(summary.iterations.size());
  result.converged = summary.termination_type == ceres::CONVERGENCE;
  result.report = summary.BriefReport();
  result.right_rotation_refined = bundle.refine_right();
  return result;
}

OutlierCounts RemoveJointBundleOutliers(JointBundleProblem* problem,
                                        const JointBundleOptions& options) {
  OutlierCounts counts;
  // Camera observations behind the camera are outliers too (the residual
  // alone cannot tell).
  const std::vector<double> camera = CameraResiduals(*problem);
  std::vector<BundleCameraObservation> kept_camera;
  kept_camera.reserve(problem->camera.size());
  // The camera centres of each point's kept observations, for the angle test.
  const bool test_angle = options.min_triangulation_angle_deg > 0;
  std::vector<std::vector<Eigen::Vector3d>> centers(test_angle ? problem->points_in_world.size()
                                                               : 0);
  for (size_t k = 0; k < problem->camera.size(); ++k) {
    const BundleCameraObservation& o = problem->camera[k];
    const Rigid3d cam_from_world =
        CamFromRig(*problem, o.right) * problem->rig_from_world[static_cast<size_t>(o.station)];
    const bool in_front = (cam_from_world * problem->points_in_world[o.point]).z() > 0;
    if (in_front && camera[k] <= options.max_reprojection_error_px) {
      kept_camera.push_back(o);
      if (test_angle) centers[o.point].push_back(cam_from_world.Inverse().translation);
    } else {
      ++counts.camera;
    }
  }
  // Points seen too rarely, or by rays that meet at too small an angle, go
  // with all their observations (seen set to 0).
  std::vector<int> seen(problem->points_in_world.size(), 0);
  for (const BundleCameraObservation& o : kept_camera) ++seen[o.point];
  if (test_angle) {
    for (size_t p = 0; p < seen.size(); ++p) {
      if (seen[p] > 0 && LargestAngleAtPointDeg(problem->points_in_world[p], centers[p]) <
                             options.min_triangulation_angle_deg) {
        seen[p] = 0;
      }
    }
  }
  std::vector<BundleCameraObservation> final_camera;
  final_camera.reserve(kept_camera.size());
  std::vector<bool> had(problem->points_in_world.size(), false);
  for (const BundleCameraObservation& o : problem->camera) had[o.point] = true;
  for (const BundleCameraObservation& o : kept_camera) {
    if (seen[o.point] >= options.min_point_observations) {
      final_camera.push_back(o);
    } else {
      ++counts.camera;
    }
  }
  for (size_t p = 0; p < seen.size(); ++p) {
    if (had[p] && seen[p] < options.min_point_observations) ++counts.points;
  }
  problem->camera = std::move(final_camera);

  const std::vector<double> lidar = LidarResiduals(*problem);
  std::vector<LidarPlaneObservation> kept_lidar;
  for (size_t k = 0; k < problem->lidar.size(); ++k) {
    if (std::abs(lidar[k]) <= options.max_lidar_error_m) {
      kept_lidar.push_back(problem->lidar[k]);
    } else {
      ++counts.lidar;
    }
  }
  problem->lidar = std::move(kept_lidar);

  const std::vector<double> joint = JointResiduals(*problem);
  std::vector<JointPlaneObservation> kept_joint;
  for (size_t k = 0; k < problem->joint.size(); ++k) {
    const JointPlaneObservation& o = problem->joint[k];
    if (std::abs(joint[k]) <= options.max_joint_error_m &&
        seen[o.point] >= options.min_point_observations) {
      kept_joint.push_back(o);
    } else {
      ++counts.joint;
    }
  }
  problem->joint = std::move(kept_joint);
  return counts;
}

}  // namespace colmap_lidar
