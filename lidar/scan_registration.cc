#include "lidar/scan_registration.h"

#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/gicp.h>
#include <pcl/search/kdtree.h>

#include "base/parallel.h"
#include "lidar/cell_key.h"

namespace colmap_lidar {

struct PreparedScanData {
  double voxel_size = 0, max_range = 0;  // the options it was thinned with
  std::vector<Eigen::Vector3d> points;   // thinned
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud;
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree;
  // GICP's per-point covariances; null below kMinPoints points.
  pcl::GeneralizedIterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ>::MatricesVectorPtr
      covariances;
};

namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZ>;
using Tree = pcl::search::KdTree<pcl::PointXYZ>;

// Fewer thinned points than this in either scan: no registration. GICP fits
// each point's covariance to its 20 nearest neighbours (PCL's default) and
// refuses a cloud with fewer; 30 leaves some margin over that.
constexpr int kMinPoints = 30;

// PCL's GICP, with its count of outer iterations (protected in PCL) exposed.
// And its per-point covariances (the spread of each point's 20 nearest
// neighbours), computed once per scan instead of once per registration.
class Gicp : public pcl::GeneralizedIterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> {
 public:
  int NumIterations() const { return nr_iterations_; }
  MatricesVectorPtr CovariancesOf(const Cloud::ConstPtr& cloud, const Tree::Ptr& tree) {
    auto covariances = std::make_shared<MatricesVector>();
    computeCovariances<pcl::PointXYZ>(cloud, tree, *covariances);
    return covariances;
  }
};

// A number for a message: 0.123, 40, 1e+30.
std::string Num(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.3g", value);
  return buffer;
}

// The finite points within max_range of the sensor (the frame's origin),
// thinned to the centroid of each voxel's points: the centroid averages the
// range noise, and on a surface it lies on the surface. Voxels in the order
// they are first met, so the output depends on the input order only.
std::vector<Eigen::Vector3d> ThinnedPoints(const std::vector<Eigen::Vector3d>& points,
                                           const ScanRegistrationOptions& options) {
  std::unordered_map<CellKey, size_t, CellKeyHash> voxel_of_key;
  std::vector<Eigen::Vector3d> sums;
  std::vector<int> counts;
  for (const Eigen::Vector3d& point : points) {
    // A non-finite point has a non-finite norm and fails the comparison.
    if (!(point.norm() <= options.max_range)) continue;
    const std::optional<CellKey> key = CellKeyOf(point, options.voxel_size);
    if (!key) continue;  // a voxel index beyond int32 (a tiny voxel_size)
    const auto [it, inserted] = voxel_of_key.emplace(*key, sums.size());
    if (inserted) {
      sums.push_back(Eigen::Vector3d::Zero());
      counts.push_back(0);
    }
    sums[it->second] += point;
    ++counts[it->second];
  }
  for (size_t i = 0; i < sums.size(); ++i) sums[i] /= counts[i];
  return sums;
}

pcl::PointXYZ ToPcl(const Eigen::Vector3d& p) {
  return pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()),
                       static_cast<float>(p.z()));
}

// PCL's float points. Within max_range of the sensor float keeps a position
// to a few micrometres at 40 m.
Cloud::Ptr ToCloud(const std::vector<Eigen::Vector3d>& points) {
  auto cloud = std::make_shared<Cloud>();
  cloud->reserve(points.size());
  for (const Eigen::Vector3d& p : points) cloud->push_back(ToPcl(p));
  return cloud;
}

// Sets result->inlier_fraction and rmse_m for result->target_from_source:
// each thinned source point, moved into the target frame, against its
// nearest thinned target point (found in float, measured in double).
void MeasureInliers(const std::vector<Eigen::Vector3d>& target,
                    const std::vector<Eigen::Vector3d>& source,
                    const Tree& tree, double inlier_distance,
                    ScanRegistration* result) {
  pcl::Indices nearest(1);
  std::vector<float> squared_distance(1);
  size_t inliers = 0;
  double sum_sq = 0;
  for (const Eigen::Vector3d& point : source) {
    const Eigen::Vector3d moved = result->target_from_source * point;
    // A point moved far beyond the target's extent has no inlier (and might
    // not fit in a float).
    if (!(moved.norm() < 1e6)) continue;
    if (tree.nearestKSearch(ToPcl(moved), 1, nearest, squared_distance) != 1) continue;
    const double distance_sq = (target[static_cast<size_t>(nearest[0])] - moved).squaredNorm();
    if (distance_sq <= inlier_distance * inlier_distance) {
      ++inliers;
      sum_sq += distance_sq;
    }
  }
  result->inlier_fraction = static_cast<double>(inliers) / static_cast<double>(source.size());
  result->rmse_m = inliers > 0 ? std::sqrt(sum_sq / static_cast<double>(inliers)) : 0;
}

// Neighbours of a target point that fit its local plane.
constexpr int kPlaneNeighbours = 20;

// The plane of each target point's kPlaneNeighbours nearest points: its
// centroid and unit normal, or a zero normal where the neighbourhood is not
// a patch of a plane: the smallest spread (variance) above a tenth of the
// middle one (an edge, a corner, clutter, as the pair selection's voxels
// judge it), or the middle one below a tenth of the largest (the points of
// one ring of a spinning LiDAR, far away: a line, whose normal could point
// anywhere about it).
struct LocalPlane {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  // The normal's own uncertainty from the fit: a tilt towards the patch's
  // axis e_i (spread lambda_i) has variance s^2 / lambda_i, with s^2 the
  // points' scatter off the plane, lambda_0 / (k - 3).
  Eigen::Matrix3d normal_covariance = Eigen::Matrix3d::Zero();
};

LocalPlane PlaneAround(const std::vector<Eigen::Vector3d>& target,
                       const Tree& tree, size_t index) {
  pcl::Indices neighbours(kPlaneNeighbours);
  std::vector<float> squared_distance(kPlaneNeighbours);
  LocalPlane plane;
  if (tree.nearestKSearch(ToPcl(target[index]), kPlaneNeighbours, neighbours, squared_distance) <
      kPlaneNeighbours) {
    return plane;
  }
  for (const auto n : neighbours) plane.center += target[static_cast<size_t>(n)];
  plane.center /= kPlaneNeighbours;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto n : neighbours) {
    const Eigen::Vector3d d = target[static_cast<size_t>(n)] - plane.center;
    scatter += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(scatter);
  const Eigen::Vector3d values = eigen.eigenvalues();  // ascending
  if (values(1) > 0 && values(0) <= 0.1 * values(1) && values(1) >= 0.1 * values(2)) {
    plane.normal = eigen.eigenvectors().col(0);
    const double scatter_sq = values(0) / (kPlaneNeighbours - 3);
    for (int i = 1; i <= 2; ++i) {
      const Eigen::Vector3d axis = eigen.eigenvectors().col(i);
      plane.normal_covariance += scatter_sq / values(i) * axis * axis.transpose();
    }
  }
  return plane;
}

// The point-to-plane problem at a transform: each thinned source point
// x = T p within inlier_distance of its nearest target point, whose
// neighbourhood is planar (centre c, normal n), gives r = n . (x - c) with
// the Jacobian [n^T, (x cross n)^T] under x -> Exp(delta) x.
struct PlaneProblem {
  Matrix6d hessian = Matrix6d::Zero();  // sum J J^T less the normals' noise (below)
  double sum_sq = 0;
  int count = 0;
};

PlaneProblem PlaneProblemAt(const Rigid3d& target_from_source,
                            const std::vector<Eigen::Vector3d>& target,
                            const std::vector<Eigen::Vector3d>& source,
                            const Tree& tree, double inlier_distance,
                            std::unordered_map<size_t, LocalPlane>* planes) {
  pcl::Indices nearest(1);
  std::vector<float> squared_distance(1);
  PlaneProblem problem;
  Matrix6d noise = Matrix6d::Zero();
  for (const Eigen::Vector3d& point : source) {
    const Eigen::Vector3d x = target_from_source * point;
    if (!(x.norm() < 1e6)) continue;
    if (tree.nearestKSearch(ToPcl(x), 1, nearest, squared_distance) != 1) continue;
    const size_t index = static_cast<size_t>(nearest[0]);
    if ((target[index] - x).squaredNorm() > inlier_distance * inlier_distance) continue;
    auto it = planes->find(index);
    if (it == planes->end()) it = planes->emplace(index, PlaneAround(target, tree, index)).first;
    const LocalPlane& plane = it->second;
    if (plane.normal.isZero()) continue;
    Vector6d jacobian;
    jacobian << plane.normal, x.cross(plane.normal);
    const double r = plane.normal.dot(x - plane.center);
    problem.hessian += jacobian * jacobian.transpose();
    // The estimated normal's noise adds A Cov(n) A^T, A = [I; [x]x], to
    // J J^T on average: information along the plane that the plane does not
    // hold (a lone wall would seem to fix the shift along it). Taken off.
    Eigen::Matrix<double, 6, 3> a;
    a.topRows<3>().setIdentity();
    a.bottomRows<3>() = CrossProductMatrix(x);
    noise += a * plane.normal_covariance * a.transpose();
    problem.sum_sq += r * r;
    ++problem.count;
  }
  // The corrected Hessian, its eigenvalues clamped at zero.
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eigen(problem.hessian - noise);
  problem.hessian = eigen.eigenvectors() * eigen.eigenvalues().cwiseMax(0.0).asDiagonal() *
                    eigen.eigenvectors().transpose();
  return problem;
}

// Sets result->information, covariance, num_plane_residuals and
// plane_residual_sigma_m (see the header) at result->target_from_source.
void MeasureUncertainty(const std::vector<Eigen::Vector3d>& target,
                        const std::vector<Eigen::Vector3d>& source,
                        const Tree& tree, double inlier_distance,
                        ScanRegistration* result) {
  std::unordered_map<size_t, LocalPlane> planes;
  const PlaneProblem problem = PlaneProblemAt(result->target_from_source, target, source, tree,
                                              inlier_distance, &planes);
  result->num_plane_residuals = problem.count;
  if (problem.count <= 6) return;
  const double sigma_sq = problem.sum_sq / (problem.count - 6);
  result->plane_residual_sigma_m = std::sqrt(sigma_sq);
  // A perfect fit (a scan onto itself) has no scatter to scale by: the
  // residuals' float rounding stands for it.
  result->information = problem.hessian / std::max(sigma_sq, 1e-12);
  result->covariance = CovarianceFromInformation(result->information);
}

}  // namespace

std::vector<Eigen::Vector3d> ThinnedForRegistration(const std::vector<Eigen::Vector3d>& points,
                                                    const ScanRegistrationOptions& options) {
  return ThinnedPoints(points, options);
}

Matrix6d CovarianceFromInformation(const Matrix6d& information) {
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eigen(0.5 * (information + information.transpose()));
  Vector6d variances;
  for (int k = 0; k < 6; ++k) {
    const double value = eigen.eigenvalues()(k);
    variances(k) = value > 1 / kUnconstrainedVariance ? 1 / value : kUnconstrainedVariance;
  }
  return eigen.eigenvectors() * variances.asDiagonal() * eigen.eigenvectors().transpose();
}

bool ScanRegistrationOptions::Check(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = "scan registration " + message;
    return false;
  };
  auto positive = [](double value) { return value > 0 && std::isfinite(value); };
  const std::pair<const char*, double> distances[] = {
      {"voxel_size", voxel_size},
      {"max_range", max_range},
      {"max_correspondence_distance", max_correspondence_distance},
      {"inlier_distance", inlier_distance}};
  for (const auto& [name, value] : distances) {
    if (!positive(value)) return fail(std::string(name) + " must be positive and finite, got " + Num(value));
  }
  if (!(coarse_correspondence_distance == 0 ||
        (std::isfinite(coarse_correspondence_distance) &&
         coarse_correspondence_distance >= max_correspondence_distance))) {
    return fail("coarse_correspondence_distance must be 0 or at least "
                "max_correspondence_distance (" + Num(max_correspondence_distance) + "), got " +
                Num(coarse_correspondence_distance));
  }
  if (max_iterations < 1) {
    return fail("max_iterations must be at least 1, got " + std::to_string(max_iterations));
  }
  if (!(min_inlier_fraction > 0 && min_inlier_fraction <= 1)) {
    return fail("min_inlier_fraction must be in (0, 1], got " + Num(min_inlier_fraction));
  }
  return true;
}

namespace {

// RegisterScans, with the uncertainty measured only when asked (restarts
// measure it once, for the one they keep).
ScanRegistration Register(const PreparedScan& prepared_target, const PreparedScan& prepared_source,
                          const Rigid3d& initial_target_from_source,
                          const ScanRegistrationOptions& options, bool measure_uncertainty) {
  for (const PreparedScan* scan : {&prepared_target, &prepared_source}) {
    if (!scan->data || scan->data->voxel_size != options.voxel_size ||
        scan->data->max_range != options.max_range) {
      throw std::invalid_argument(
          "a scan prepared for registration with other voxel_size or max_range options");
    }
  }
  const PreparedScanData& target_data = *prepared_target.data;
  const PreparedScanData& source_data = *prepared_source.data;
  const std::vector<Eigen::Vector3d>& target = target_data.points;
  const std::vector<Eigen::Vector3d>& source = source_data.points;
  ScanRegistration result;
  result.target_from_source = initial_target_from_source;
  result.num_target_points = static_cast<int>(target.size());
  result.num_source_points = static_cast<int>(source.size());
  if (result.num_target_points < kMinPoints || result.num_source_points < kMinPoints) {
    result.failure = "too few points: " + std::to_string(target.size()) + " in the target and " +
                     std::to_string(source.size()) + " in the source after thinning to " +
                     Num(options.voxel_size) + " m voxels within " + Num(options.max_range) +
                     " m (at least " + std::to_string(kMinPoints) + " each)";
    return result;
  }
  if (!initial_target_from_source.rotation.coeffs().allFinite() ||
      !initial_target_from_source.translation.allFinite() ||
      initial_target_from_source.rotation.norm() == 0) {
    result.failure = "the initial target_from_source is not finite";
    return result;
  }

  // GICP in float, as PCL instantiates it. Its stopping rule is PCL's: the
  // transform changed by less than 5e-4 m / 2e-3 (rotation matrix entries)
  // in the last iteration, or max_iterations were done. Coarse to fine: each
  // pass starts from the last one's result; the second reuses the first's
  // KD-trees and covariances.
  Gicp gicp;
  gicp.setInputTarget(target_data.cloud);
  gicp.setSearchMethodTarget(target_data.tree, /*force_no_recompute=*/true);
  gicp.setTargetCovariances(target_data.covariances);
  gicp.setInputSource(source_data.cloud);
  gicp.setSearchMethodSource(source_data.tree, /*force_no_recompute=*/true);
  gicp.setSourceCovariances(source_data.covariances);
  gicp.setMaximumIterations(options.max_iterations);
  std::vector<double> radii = {options.max_correspondence_distance};
  if (options.coarse_correspondence_distance > 0) {
    radii.insert(radii.begin(), options.coarse_correspondence_distance);
  }
  const Rigid3d initial(initial_target_from_source.rotation.normalized(),
                        initial_target_from_source.translation);
  Eigen::Matrix4f solved = initial.ToMatrix4().cast<float>();
  Cloud aligned;
  for (const double radius : radii) {
    gicp.setMaxCorrespondenceDistance(radius);
    gicp.align(aligned, solved);
    result.num_iterations += gicp.NumIterations();
    // PCL gives up without converging when fewer than 4 source points have
    // a target point within the radius (a guess far off, or scans that do
    // not overlap): the initial transform stays.
    if (!gicp.hasConverged()) {
      result.failure = "GICP did not converge within " + Num(radius) +
                       " m (too few correspondences: a guess far off, or no overlap?)";
      break;
    }
    solved = gicp.getFinalTransformation();
    if (!solved.allFinite()) {
      result.failure = "GICP returned a non-finite transform";
      break;
    }
  }
  if (result.failure.empty()) {
    result.target_from_source = Rigid3d::FromMatrix(solved.cast<double>().topRows<3>());
  }
  const Tree& tree = *target_data.tree;
  MeasureInliers(target, source, tree, options.inlier_distance, &result);
  if (result.failure.empty() && result.inlier_fraction < options.min_inlier_fraction) {
    result.failure = "inlier fraction " + Num(result.inlier_fraction) +
                     " below min_inlier_fraction " + Num(options.min_inlier_fraction) +
                     " (source points within " + Num(options.inlier_distance) +
                     " m of a target point)";
  }
  result.success = result.failure.empty();
  if (result.success && measure_uncertainty) {
    MeasureUncertainty(target, source, tree, options.inlier_distance, &result);
  }
  return result;
}

}  // namespace

PreparedScan PrepareScanForRegistration(const std::vector<Eigen::Vector3d>& points,
                                        const ScanRegistrationOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  auto data = std::make_shared<PreparedScanData>();
  data->voxel_size = options.voxel_size;
  data->max_range = options.max_range;
  data->points = ThinnedPoints(points, options);
  data->cloud = ToCloud(data->points);
  data->tree = std::make_shared<Tree>();
  if (!data->points.empty()) data->tree->setInputCloud(data->cloud);
  // GICP refuses a cloud of fewer points than its neighbours; Register
  // refuses such a scan before GICP sees it.
  if (data->points.size() >= static_cast<size_t>(kMinPoints)) {
    data->covariances = Gicp().CovariancesOf(data->cloud, data->tree);
  }
  PreparedScan prepared;
  prepared.data = std::move(data);
  return prepared;
}

ScanRegistration RegisterScans(const PreparedScan& target, const PreparedScan& source,
                               const Rigid3d& initial_target_from_source,
                               const ScanRegistrationOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  return Register(target, source, initial_target_from_source, options, true);
}

ScanRegistration RegisterScans(const std::vector<Eigen::Vector3d>& target_points,
                               const std::vector<Eigen::Vector3d>& source_points,
                               const Rigid3d& initial_target_from_source,
                               const ScanRegistrationOptions& options) {
  return RegisterScans(PrepareScanForRegistration(target_points, options),
                       PrepareScanForRegistration(source_points, options),
                       initial_target_from_source, options);
}

bool RegistrationRestarts::Check(std::string* error) const {
  if (!(translation_m >= 0 && std::isfinite(translation_m))) {
    if (error) {
      *error = "registration restarts: translation_m must be finite and >= 0, got " +
               Num(translation_m);
    }
    return false;
  }
  if (!(rotation_deg >= 0 && rotation_deg <= 180)) {
    if (error) {
      *error = "registration restarts: rotation_deg must be in [0, 180], got " + Num(rotation_deg);
    }
    return false;
  }
  return true;
}

ScanRegistration RegisterScansWithRestarts(const std::vector<Eigen::Vector3d>& target_points,
                                           const std::vector<Eigen::Vector3d>& source_points,
                                           const Rigid3d& initial_target_from_source,
                                           const ScanRegistrationOptions& options,
                                           const RegistrationRestarts& restarts,
                                           int num_threads) {
  std::string error;
  if (!restarts.Check(&error)) throw std::invalid_argument(error);
  return RegisterScansWithRestarts(PrepareScanForRegistration(target_points, options),
                                   PrepareScanForRegistration(source_points, options),
                                   initial_target_from_source, options, restarts, num_threads);
}

ScanRegistration RegisterScansWithRestarts(const PreparedScan& target_points,
                                           const PreparedScan& source_points,
                                           const Rigid3d& initial_target_from_source,
                                           const ScanRegistrationOptions& options,
                                           const RegistrationRestarts& restarts,
                                           int num_threads) {
  std::string error;
  if (!options.Check(&error) || !restarts.Check(&error)) throw std::invalid_argument(error);
  // The seeds: the guess, then the guess moved by Exp(delta) for delta
  // +-translation_m along the target's x and y axes and +-rotation_deg about
  // its z axis (where they are not zero).
  std::vector<Vector6d> deltas(1, Vector6d::Zero());
  const double rad = restarts.rotation_deg * M_PI / 180;
  for (const auto& [index, size] : {std::pair<int, double>{0, restarts.translation_m},
                                    {1, restarts.translation_m}, {5, rad}}) {
    if (size == 0) continue;
    for (const double sign : {1.0, -1.0}) {
      Vector6d delta = Vector6d::Zero();
      delta(index) = sign * size;
      deltas.push_back(delta);
    }
  }
  std::vector<ScanRegistration> results(deltas.size());
  ParallelFor(deltas.size(), num_threads, [&](size_t k) {
    results[k] = Register(target_points, source_points,
                          Exp(deltas[k]) * initial_target_from_source, options, false);
  });
  // The guess's own result where it registered, else the first restart's
  // that did.
  size_t kept = 0;
  while (kept + 1 < results.size() && !results[kept].success) ++kept;
  if (!results[kept].success) kept = 0;
  ScanRegistration result = results[kept];
  result.num_restarts = static_cast<int>(results.size()) - 1;
  if (!result.success) return result;
  Matrix6d scatter = Matrix6d::Zero();
  for (size_t k = 0; k < results.size(); ++k) {
    if (k == kept || !results[k].success) continue;
    const Vector6d d = Log(results[k].target_from_source * result.target_from_source.Inverse());
    scatter += d * d.transpose();
    result.restart_offsets.push_back(d);
  }
  const int registered = static_cast<int>(result.restart_offsets.size());
  result.num_restarts_registered = registered;
  result.restart_scatter = scatter / (registered + 1);
  MeasureUncertainty(target_points.data->points, source_points.data->points,
                     *target_points.data->tree, options.inlier_distance, &result);
  result.covariance += result.restart_scatter;
  return result;
}

}  // namespace colmap_lidar
