// Pairwise registration of two LiDAR scans: the transform that lays a source
// scan onto a target scan, refined by PCL's Generalized ICP (Segal et al.,
// plane-to-plane ICP) from an initial guess. For chaining station scans into
// a rough common frame (the later select_pairs stage); not a global
// registration: the initial guess must be within reach of the coarse pass
// (below). Each scan is in its own sensor's frame (sensor at the origin),
// metres. PCL stays inside the .cc.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "base/rigid3.h"

namespace colmap_lidar {

struct ScanRegistrationOptions {
  // m: both scans are thinned to one point per voxel (the centroid of the
  // voxel's points, voxel floor(p / voxel_size) of lidar/cell_key.h) before
  // anything else: GICP's cost grows with the points, and the near field of
  // a spinning LiDAR, far denser than the rest, would otherwise outweigh it.
  double voxel_size = 0.2;
  double max_range = 40;  // m: points farther from the sensor are left out
  // m: GICP pairs a source point with its nearest target point only within
  // this radius (the final pass's).
  double max_correspondence_distance = 1.0;
  // m: a first GICP pass with this wider radius pulls in an initial guess
  // farther off, then max_correspondence_distance refines from its result.
  // Measured from identity in the test's rooms: stations 3 m and 20-25
  // degrees apart fail with 1 m alone (inlier fraction 0.27-0.29) and are
  // found to 1 mm with this pass; 45 degrees (1.6 m apart) still are, 60 no
  // longer. 0: no coarse pass.
  double coarse_correspondence_distance = 3.0;
  int max_iterations = 60;  // GICP's outer iterations (correspondences + solve), per pass
  double inlier_distance = 0.25;  // m, for the result's inlier fraction
  // Below it the registration failed. A weak check indoors: in the test's
  // rooms correct registrations give 0.74-0.87, but wrong ones that lay floor,
  // ceiling and walls on each other (slid 5-10 m along the room, turned by
  // 60-180 degrees) give 0.32-0.53, and another room up to 0.28.
  double min_inlier_fraction = 0.3;
  // Positive finite distances (coarse_correspondence_distance 0 or at least
  // max_correspondence_distance), max_iterations >= 1, min_inlier_fraction
  // in (0, 1]. The message names the option and its value.
  bool Check(std::string* error) const;
};

struct ScanRegistration {
  // GICP converged and inlier_fraction >= min_inlier_fraction. PCL counts
  // stopping at max_iterations as converged (num_iterations tells); the
  // inlier fraction is the check that matters.
  bool success = false;
  // The refined transform; the initial one when the registration failed
  // before solving (too few points, a non-finite initial transform) or GICP
  // gave up (no convergence, a non-finite result).
  Rigid3d target_from_source;
  // Share of the source's thinned points within inlier_distance of a thinned
  // target point once moved by target_from_source (as reported, so also for
  // a failure after thinning).
  double inlier_fraction = 0;
  // RMS distance of those inliers to their nearest target point; point to
  // point, so it holds the voxels' sampling too (about 0.1 m at 0.2 m voxels
  // for a perfect alignment), not the alignment error alone.
  double rmse_m = 0;
  int num_source_points = 0, num_target_points = 0;  // after thinning
  int num_iterations = 0;  // GICP's outer iterations, both passes
  std::string failure;     // why not success, in words; empty on success
  // The alignment's uncertainty at the optimum (set on success, zero
  // otherwise): the inverse Hessian of the point-to-plane cost of the
  // thinned source points against the planes of their nearest thinned
  // target points (where the target's neighbourhood is planar), scaled by
  // the residuals' own variance, sigma^2 = sum r^2 / (n - 6). Twist order
  // [translation (m); rotation (rad)] of base/rigid3.h's Log, as a left
  // perturbation: true = Exp(delta) * target_from_source. A direction the
  // planes do not constrain (along a lone flat wall) has an information of
  // zero; the covariance then carries kUnconstrainedVariance there.
  Matrix6d covariance = Matrix6d::Zero();
  Matrix6d information = Matrix6d::Zero();  // the Hessian / sigma^2, finite everywhere
  int num_plane_residuals = 0;   // source points with a planar target neighbourhood
  double plane_residual_sigma_m = 0;
  // RegisterScansWithRestarts only (zero from RegisterScans): the restarts
  // run, those that registered, and the second moment of their results
  // about the kept one (included in `covariance`).
  int num_restarts = 0, num_restarts_registered = 0;
  Matrix6d restart_scatter = Matrix6d::Zero();
  // Where each restart that registered stopped, as the left perturbation
  // Log(restart * kept^-1) of the kept result (twist order as `covariance`).
  std::vector<Vector6d> restart_offsets;
};

// m^2 or rad^2: the variance given to a direction of no information, 10 m
// or 10 rad of standard deviation, far beyond the motions between stations
// whose scans overlap: nothing is known. Not larger: an eigen-direction of
// no information is mostly translation with a trace of rotation (1e-4 rad
// per metre on a lone wall), and that trace times this variance must stay
// well below a degree in the rotation's marginal.
inline constexpr double kUnconstrainedVariance = 1e2;

// The covariance of `information` (symmetric, positive semi-definite),
// with kUnconstrainedVariance where an eigen-direction carries less than
// 1 / kUnconstrainedVariance.
Matrix6d CovarianceFromInformation(const Matrix6d& information);

// The points RegisterScans works on: the finite points within max_range,
// one per voxel of voxel_size (the centroid of its points). Thinned points
// thin to themselves, so a caller that keeps many scans for many
// registrations may keep them thinned: the registrations are the same.
std::vector<Eigen::Vector3d> ThinnedForRegistration(const std::vector<Eigen::Vector3d>& points,
                                                    const ScanRegistrationOptions& options);

// A scan prepared once for many registrations (a backbone's chain, its
// direct pairs, and each one's restarts): its thinned points (as
// ThinnedForRegistration), their search tree and GICP's per-point
// covariances. Shared and read-only: cheap to copy, safe to use from
// several threads. A registration gives the same result from prepared scans
// as from the points they were prepared from, with the same options (other
// voxel_size or max_range: std::invalid_argument).
struct PreparedScanData;
struct PreparedScan {
  std::shared_ptr<const PreparedScanData> data;  // null: not prepared
};
PreparedScan PrepareScanForRegistration(const std::vector<Eigen::Vector3d>& points,
                                        const ScanRegistrationOptions& options);

// Registers `source_points` (in the source sensor's frame) onto
// `target_points` (target frame), GICP from initial_target_from_source.
// Non-finite points and points beyond max_range are ignored. Fewer than 30
// points left in either scan after thinning: failure "too few points ...";
// a non-finite initial transform: failure "the initial target_from_source is
// not finite" (its quaternion need not be unit; it is normalised).
// A failure is a result with a reason, never an exception; throws
// std::invalid_argument for bad options only. Deterministic: the same input
// gives the same result.
ScanRegistration RegisterScans(const std::vector<Eigen::Vector3d>& target_points,
                               const std::vector<Eigen::Vector3d>& source_points,
                               const Rigid3d& initial_target_from_source,
                               const ScanRegistrationOptions& options);
ScanRegistration RegisterScans(const PreparedScan& target, const PreparedScan& source,
                               const Rigid3d& initial_target_from_source,
                               const ScanRegistrationOptions& options);

// Where a registration stops is evidence only when it stops there from
// anywhere near: along a wall seen alone, or a corner seen from one side,
// the cost is flat and GICP stops wherever its steps become small, while the
// Hessian at that point may still claim centimetres. The restarts measure
// it: the registration is repeated from the initial guess moved by
// +-translation_m along the target frame's x and y axes and turned by
// +-rotation_deg about its z axis (a spinning LiDAR's axis; the platform
// moves across it), within the coarse pass's reach.
struct RegistrationRestarts {
  double translation_m = 1.5;  // half the coarse pass's default radius
  double rotation_deg = 20;    // found from identity to 1 mm in the tests' rooms
  bool Check(std::string* error) const;  // finite, >= 0; rotation at most 180
};

// RegisterScans from the initial guess and from each restart. Keeps the
// guess's own result (the first restart's that registered, where it did
// not) and adds to its covariance the second moment, about it, of every
// result that registered (itself included, as zero): a place the
// registration could as well have stopped, so its distance is part of the
// uncertainty. No fit decides between them, because the inlier fraction is
// no likelihood: on the building loops of ../shared/scenes restarts that
// stopped a metre away along a wall had higher fractions than the true
// motion (0.78 against 0.75), and along a lone wall the fraction falls from
// 1.0 to 0.69 for a shift of 1.5 m (the rings of a spinning LiDAR on the
// ground coincide only where the two sensors stand alike), more than it
// falls at a truly worse optimum (0.61 to 0.44 where a restart in a street
// of pillars 4-5 m apart ended at the next pillars). Where the scans repeat
// within the restarts' reach, the covariance therefore covers the repeat:
// the backbone then decides nothing there rather than something wrong. The
// seeds run on num_threads (-1 = all cores).
ScanRegistration RegisterScansWithRestarts(const std::vector<Eigen::Vector3d>& target_points,
                                           const std::vector<Eigen::Vector3d>& source_points,
                                           const Rigid3d& initial_target_from_source,
                                           const ScanRegistrationOptions& options,
                                           const RegistrationRestarts& restarts,
                                           int num_threads);
ScanRegistration RegisterScansWithRestarts(const PreparedScan& target, const PreparedScan& source,
                                           const Rigid3d& initial_target_from_source,
                                           const ScanRegistrationOptions& options,
                                           const RegistrationRestarts& restarts,
                                           int num_threads);

}  // namespace colmap_lidar
