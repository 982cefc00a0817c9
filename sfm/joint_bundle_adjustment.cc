#include "sfm/joint_bundle_adjustment.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>
#include <thread>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <Eigen/Geometry>

#include "base/parallel.h"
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

JointBundleSummary SolveJointBundle(JointBundleProblem* problem,
                                    const JointBundleOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  CheckIndices(*problem);

  // One Huber loss per kind of residual, shared by its blocks (not one
  // allocation per block); they outlive the problem. Huber on the whitened
  // residual: the scale in sigmas.
  ceres::HuberLoss camera_loss(options.camera_huber_px / options.camera_sigma_px);
  ceres::HuberLoss lidar_loss(options.lidar_huber_m / options.lidar_sigma_m);
  ceres::HuberLoss joint_loss(options.joint_huber_m / options.joint_sigma_m);
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem ceres_problem(problem_options);
  // The residual blocks take the analytic cost functions of
  // stereo_rig/residuals.h (the same residuals as the functors' automatic
  // differentiation, at a fraction of its cost); the problem owns them.
  std::set<int> stations;
  std::set<size_t> points;
  for (const BundleCameraObservation& o : problem->camera) points.insert(o.point);
  Rigid3d& lidar = problem->lidar_from_rig;
  // The LiDAR takes part when it has a residual; only then is the right
  // camera's rotation refined (without a metric depth its turn about the
  // vertical is all but a change of scale).
  const bool lidar_used =
      (options.use_lidar && !problem->lidar.empty()) ||
      (options.use_joint && std::any_of(problem->joint.begin(), problem->joint.end(),
                                        [&points](const JointPlaneObservation& o) {
                                          return points.count(o.point) > 0;
                                        }));
  const bool refine_right = options.refine_right_from_left_rotation && lidar_used &&
                            std::any_of(problem->camera.begin(), problem->camera.end(),
                                        [](const BundleCameraObservation& o) { return o.right; });
  const Eigen::Vector3d right_center_in_rig = problem->right_from_left.Inverse().translation;
  Eigen::Quaterniond right_rotation = problem->right_from_left.rotation;
  for (const BundleCameraObservation& o : problem->camera) {
    Rigid3d& pose = problem->rig_from_world[static_cast<size_t>(o.station)];
    if (o.right && refine_right) {
      ceres_problem.AddResidualBlock(
          new RightCameraReprojectionCost(right_center_in_rig, o.xy, o.focal_px,
                                          options.camera_sigma_px),
          &camera_loss, pose.rotation.coeffs().data(),
          pose.translation.data(), problem->points_in_world[o.point].data(),
          right_rotation.coeffs().data());
    } else if (!o.right) {
      // The rig's frame is the left camera's.
      ceres_problem.AddResidualBlock(
          new RigCameraReprojectionCost(o.xy, o.focal_px, options.camera_sigma_px), &camera_loss,
          pose.rotation.coeffs().data(), pose.translation.data(),
          problem->points_in_world[o.point].data());
    } else {
      ceres_problem.AddResidualBlock(
          new ReprojectionCost(CamFromRig(*problem, o.right), o.xy, o.focal_px,
                               options.camera_sigma_px),
          &camera_loss, pose.rotation.coeffs().data(),
          pose.translation.data(), problem->points_in_world[o.point].data());
    }
    stations.insert(o.station);
  }
  if (options.use_lidar) {
    for (const LidarPlaneObservation& o : problem->lidar) {
      Rigid3d& a = problem->rig_from_world[static_cast<size_t>(o.station_a)];
      Rigid3d& b = problem->rig_from_world[static_cast<size_t>(o.station_b)];
      ceres_problem.AddResidualBlock(
          new LidarPointToPlaneCost(o.point_in_lidar_a, o.plane_center_in_lidar_b,
                                    o.plane_normal_in_lidar_b, options.lidar_sigma_m),
          &lidar_loss, a.rotation.coeffs().data(),
          a.translation.data(), b.rotation.coeffs().data(), b.translation.data(),
          lidar.rotation.coeffs().data(), lidar.translation.data());
      stations.insert(o.station_a);
      stations.insert(o.station_b);
    }
  }
  if (options.use_joint) {
    for (const JointPlaneObservation& o : problem->joint) {
      // A point no camera sees would be held by its planes alone.
      if (points.count(o.point) == 0) continue;
      Rigid3d& pose = problem->rig_from_world[static_cast<size_t>(o.station)];
      ceres_problem.AddResidualBlock(
          new TwoRowJointPointToPlaneCost(o.plane_center_in_lidar, o.plane_normal_in_lidar,
                                          options.joint_sigma_m),
          &joint_loss,
          problem->points_in_world[o.point].data(), pose.rotation.coeffs().data(),
          pose.translation.data(), lidar.rotation.coeffs().data(), lidar.translation.data());
      stations.insert(o.station);
    }
  }
  if (stations.count(problem->fixed_station) == 0) {
    throw std::invalid_argument("joint bundle adjustment: the fixed station " +
                                std::to_string(problem->fixed_station) +
                                " has no observation");
  }
  for (int s : stations) {
    Rigid3d& pose = problem->rig_from_world[static_cast<size_t>(s)];
    ceres_problem.SetManifold(pose.rotation.coeffs().data(), new ceres::EigenQuaternionManifold());
  }
  Rigid3d& fixed = problem->rig_from_world[static_cast<size_t>(problem->fixed_station)];
  ceres_problem.SetParameterBlockConstant(fixed.rotation.coeffs().data());
  ceres_problem.SetParameterBlockConstant(fixed.translation.data());
  if (lidar_used) {
    ceres_problem.SetManifold(lidar.rotation.coeffs().data(), new ceres::EigenQuaternionManifold());
    if (!options.refine_lidar_from_rig) {
      ceres_problem.SetParameterBlockConstant(lidar.rotation.coeffs().data());
      ceres_problem.SetParameterBlockConstant(lidar.translation.data());
    }
  }
  if (refine_right) {
    ceres_problem.SetManifold(right_rotation.coeffs().data(), new ceres::EigenQuaternionManifold());
  }

  ceres::Solver::Options solver_options;
  // Points are eliminated (Schur); the reduced system over the poses is
  // small and dense up to a few hundred stations.
  solver_options.linear_solver_type =
      stations.size() <= 200 ? ceres::DENSE_SCHUR : ceres::SPARSE_SCHUR;
  solver_options.max_num_iterations = options.max_num_iterations;
  solver_options.num_threads = EffectiveNumThreads(options.num_threads);
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.gradient_tolerance = 1e-12;
  solver_options.parameter_tolerance = 1e-10;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &ceres_problem, &summary);
  for (int s : stations) problem->rig_from_world[static_cast<size_t>(s)].rotation.normalize();
  lidar.rotation.normalize();
  if (refine_right) {
    right_rotation.normalize();
    problem->right_from_left = Rigid3d(right_rotation, -(right_rotation * right_center_in_rig));
  }
  JointBundleSummary result;
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;
  result.num_iterations = static_cast<int>(summary.iterations.size());
  result.converged = summary.termination_type == ceres::CONVERGENCE;
  result.report = summary.BriefReport();
  result.right_rotation_refined = refine_right;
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
  for (size_t k = 0; k < problem->camera.size(); ++k) {
    const BundleCameraObservation& o = problem->camera[k];
    const Rigid3d cam_from_world =
        CamFromRig(*problem, o.right) * problem->rig_from_world[static_cast<size_t>(o.station)];
    const bool in_front = (cam_from_world * problem->points_in_world[o.point]).z() > 0;
    if (in_front && camera[k] <= options.max_reprojection_error_px) {
      kept_camera.push_back(o);
    } else {
      ++counts.camera;
    }
  }
  // Points seen too rarely go with all their observations.
  std::vector<int> seen(problem->points_in_world.size(), 0);
  for (const BundleCameraObservation& o : kept_camera) ++seen[o.point];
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
