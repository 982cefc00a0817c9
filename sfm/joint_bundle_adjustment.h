// Joint LiDAR-camera bundle adjustment (paper, "Joint Pose Refinement"), the
// optimiser alone: given the observations, it refines the station poses
// (rig_from_world), the visual points and lidar_from_rig together, with a
// Huber loss on three kinds of residual:
//   - camera: reprojection of a point through the rig into the left or the
//     right image, pixels (ReprojectionError, RightCameraReprojectionError);
//   - LiDAR: a key point of scan a, mapped into scan b, against the local
//     plane of scan b there, metres (LidarPointToPlaneError);
//   - joint: a visual point, mapped into scan b, against the local plane of
//     scan b there, metres (JointPointToPlaneError);
// each solved with its analytic Jacobian (the ...Cost classes of
// stereo_rig/residuals.h, checked against automatic differentiation).
// Which key point meets which plane is decided outside (sfm/joint_refinement.h
// finds the planes and re-associates each round); this file only solves and
// removes outliers. Observations of the camera are given undistorted, as
// normalised image coordinates with the focal length that turns them back
// into pixels, so the intrinsics stay fixed and need no template code.
//
// The gauge: one station is held fixed; the stereo baseline and the LiDAR
// fix the scale. The right camera is right_from_left * rig (the rig frame is
// the left camera's). Its position in the rig (the baseline) is held; its
// rotation may be refined where the LiDAR is used: a turn of the right
// camera about the vertical by a few hundredths of a degree is a constant
// disparity offset, which biases every stereo depth at range (KITTI's
// calibration has one of about 0.5 px, a 1% scale error) and which only a
// metric depth, the LiDAR's, sees. Whether a turn is kept is decided by the
// caller (sfm/joint_refinement.h: only a turn the images can resolve).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "base/rigid3.h"

namespace colmap_lidar {

struct BundleCameraObservation {
  int station = -1;
  bool right = false;  // false: the left camera (the rig frame)
  size_t point = 0;    // index into the points
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();  // normalised image coordinates
  double focal_px = 1;  // pixels per normalised unit (the camera's mean focal length)
  // Bookkeeping for the caller (the model's track element); not used here.
  uint32_t image_id = 0;
  uint32_t point2D_idx = 0;
};

// A key point of scan a and the plane of scan b it lies on, each in its own
// scan's frame.
struct LidarPlaneObservation {
  int station_a = -1;
  Eigen::Vector3d point_in_lidar_a = Eigen::Vector3d::Zero();
  int station_b = -1;
  Eigen::Vector3d plane_center_in_lidar_b = Eigen::Vector3d::Zero();
  Eigen::Vector3d plane_normal_in_lidar_b = Eigen::Vector3d::UnitZ();  // unit
};

// A visual point and the plane of one station's scan it lies on.
struct JointPlaneObservation {
  size_t point = 0;
  int station = -1;
  Eigen::Vector3d plane_center_in_lidar = Eigen::Vector3d::Zero();
  Eigen::Vector3d plane_normal_in_lidar = Eigen::Vector3d::UnitZ();  // unit
};

// What is known of lidar_from_rig besides the observations: the given
// calibration and its uncertainty, in the coordinates
//   e = [rotation vector of R R_given^T (rad); t - t_given (m)]
// (R, t of lidar_from_rig: the rotation in the LiDAR's frame, the
// translation that of lidar_from_rig). Either per-kind sigmas or a full
// covariance of e.
// The default (rig.json without lidar_from_rig_sigma or _covariance):
// 1 degree and 5 cm per axis, what a calibration by hand or from a drawing
// is good for.
struct ExtrinsicPrior {
  Rigid3d lidar_from_rig;
  double sigma_rotation_deg = 1.0;   // each axis
  double sigma_translation_m = 0.05; // each axis
  std::optional<Matrix6d> covariance;
  Matrix6d Information() const;
  bool Check(std::string* error) const;
};

// The marginal information of e and the cost's gradient over e at a state
// (the poses, the points and the right camera eliminated: the Gauss-Newton
// step of e from the state is -information^-1 gradient), both of the
// residuals weighted by their sigmas, without the Huber loss.
struct ExtrinsicMarginal {
  Matrix6d information = Matrix6d::Zero();
  Vector6d gradient = Vector6d::Zero();
};

// How well the observations constrain the extrinsic: the marginal
// information of e (the poses, the points and the right camera eliminated)
// and, after DecideObservedDirections, the directions held at the given
// value and the standard deviations of e with the prior and the holds.
struct ExtrinsicObservability {
  bool estimated = false;
  std::string reason;  // why not, when not estimated
  Matrix6d data_information = Matrix6d::Zero();
  Vector6d data_gradient = Vector6d::Zero();
  // With both kinds of LiDAR residual: the camera residuals with the
  // LiDAR-LiDAR ones alone, and with the joint ones alone (what each kind
  // makes of the extrinsic by itself).
  std::optional<ExtrinsicMarginal> with_lidar_only, with_joint_only;
  // With LiDAR residuals on at least four stations: the camera residuals
  // with the LiDAR residuals (both kinds) of the first half of those
  // stations (by index) alone, and with those of the second half alone
  // (a LiDAR-LiDAR residual between the halves in neither): what two
  // disjoint sets of scans make of the extrinsic.
  std::optional<ExtrinsicMarginal> with_first_half, with_second_half;
  int split_station = -1;
  std::vector<Vector6d> held;          // unit directions in e
  Eigen::MatrixXd held_rows;           // rows r with r * e = 0 held (whitened)
  // The prior's whitening W (W^T W = its information) and the directions
  // refined, as unit vectors in whitened coordinates e' = W e.
  Matrix6d whitening = Matrix6d::Identity();
  std::vector<Vector6d> observed_whitened;
  Matrix6d covariance = Matrix6d::Zero();
  Vector6d sigma = Vector6d::Zero();   // rotation x y z (deg), translation x y z (m)
};

struct JointBundleProblem {
  std::vector<Rigid3d> rig_from_world;  // by station index
  int fixed_station = -1;               // held fixed (the gauge); must be observed
  Rigid3d lidar_from_rig;
  // With refine_lidar_from_rig: the prior term of the extrinsic, and the
  // rows of the held directions (ExtrinsicObservability::held_rows; none:
  // every direction refined).
  std::optional<ExtrinsicPrior> extrinsic_prior;
  Eigen::MatrixXd extrinsic_held_rows = Eigen::MatrixXd(0, 6);
  Rigid3d right_from_left;
  std::vector<Eigen::Vector3d> points_in_world;
  std::vector<BundleCameraObservation> camera;
  std::vector<LidarPlaneObservation> lidar;
  std::vector<JointPlaneObservation> joint;
};

struct JointBundleOptions {
  // Residuals are divided by their sigma; the Huber loss starts at
  // huber_* (same unit as the residual).
  double camera_sigma_px = 1.0;
  double lidar_sigma_m = 0.02;
  double joint_sigma_m = 0.02;
  double camera_huber_px = 2.0;
  double lidar_huber_m = 0.04;
  double joint_huber_m = 0.04;
  // Outlier thresholds of RemoveJointBundleOutliers (the defaults).
  double max_reprojection_error_px = 4.0;
  double max_lidar_error_m = 0.1;
  double max_joint_error_m = 0.1;
  // A point keeps at least this many camera observations, or it is removed
  // with all its observations.
  int min_point_observations = 2;
  // And a point whose kept camera observations' rays meet at less than
  // this (their largest angle at the point, degrees) goes too: the
  // adjustment can move a point with nearly parallel rays far along them,
  // towards infinity, where it reprojects well and tells nothing; there it
  // would also make Ceres's relative step size, taken over all parameters,
  // read as converged after one step. 0: no such test.
  double min_triangulation_angle_deg = 1.0;
  bool refine_lidar_from_rig = true;
  // The right camera's rotation relative to the left one (the baseline
  // stays as given), where LiDAR or joint residuals are used.
  bool refine_right_from_left_rotation = true;
  bool use_lidar = true;  // LiDAR-LiDAR residuals
  bool use_joint = true;  // visual point to LiDAR plane residuals
  int max_num_iterations = 50;
  // The solve stops when an iteration lowers the cost by less than this
  // fraction (Ceres' function_tolerance).
  double function_tolerance = 1e-8;
  int num_threads = 1;  // -1 = all cores
  bool Check(std::string* error) const;
};

// RMS and median of one kind of residual (pixels or metres, unweighted),
// and a histogram of their magnitudes on fixed edges, so that two states
// (before and after the adjustment) can be drawn on the same axis: edge 0
// is 0, edge k > 0 is unit * 2^((k - 1) / 2) (unit 0.05 px for the camera,
// 1 mm for the planes), up to 2^10 units; counts[k] holds the residuals in
// [edge k, edge k + 1), the last one everything from its edge up.
struct ResidualStats {
  size_t count = 0;
  double rms = 0;
  double median = 0;
  std::vector<double> histogram_edges;
  std::vector<size_t> histogram_counts;
};

struct JointBundleStats {
  ResidualStats camera, lidar, joint;
};

// The residuals of every observation at the problem's current state:
// pixels (the norm of the 2-vector) for the camera, metres (signed) for the
// planes.
std::vector<double> CameraResiduals(const JointBundleProblem& problem);
std::vector<double> LidarResiduals(const JointBundleProblem& problem);
std::vector<double> JointResiduals(const JointBundleProblem& problem);
JointBundleStats ComputeJointBundleStats(const JointBundleProblem& problem);

struct JointBundleSummary {
  double initial_cost = 0;  // Ceres cost (weighted, with the loss)
  double final_cost = 0;
  int num_iterations = 0;
  bool converged = false;
  std::string report;  // Ceres' one-line report
  bool right_rotation_refined = false;
};

// The marginal information of the extrinsic at the problem's state, from
// the Jacobian of every residual (weighted by its sigma, without the Huber
// loss: what the geometry of the observations gives) with the extrinsic free
// (estimated = false, with the reason, when the LiDAR takes no part or
// there are more than 400 stations).
ExtrinsicObservability EstimateExtrinsicObservability(const JointBundleProblem& problem,
                                                      const JointBundleOptions& options);
// The rule: in the prior's whitened coordinates (where the prior's
// information is the identity), each eigen-direction of the data's
// information is refined when its eigenvalue is at least
// min_information_ratio (the data know it at least that much better than
// the prior) and held otherwise; every direction is refined when the
// information was not estimated (more than 400 stations). Fills held,
// held_rows, observed_whitened, covariance, sigma.
// `distrusted` (whitened unit vectors) are held as well.
void DecideObservedDirections(const Matrix6d& prior_information, double min_information_ratio,
                              ExtrinsicObservability* observability,
                              const std::vector<Vector6d>& distrusted = {});
// The cross-check of the two kinds of LiDAR residual along one direction:
// the change of e the residuals together make along it, and what the
// camera residuals with the LiDAR-LiDAR ones alone and with the joint ones
// alone make of it (Gauss-Newton estimates from the state, with the
// prior), in the prior's sigmas, with their standard deviations and that of
// their difference.
struct ExtrinsicCrossCheck {
  Vector6d direction_whitened = Vector6d::Zero();  // unit vector, whitened
  Vector6d direction = Vector6d::Zero();           // unit vector in e
  double change = 0, with_lidar_only = 0, with_joint_only = 0;
  double sigma = 0, sigma_lidar_only = 0, sigma_joint_only = 0;
  bool supported = true;
};
// After DecideObservedDirections, with both kinds (with_lidar_only and
// with_joint_only; otherwise nothing is checked): within the refined
// subspace, greedily, the direction along which the two kinds disagree
// most in their sigmas, then the same in the rest, until the largest
// disagreement left is within significant_sigmas of its sigma. A direction
// where they disagree beyond that is unsupported when the calibration
// stands by one kind: one of them finds it within significant_sigmas of
// its own sigma, or it lies between the two. The move is then one kind's
// systematic error (KITTI's scans, whose beams' elevations are off by a
// fraction of a degree, tilt the extrinsic by the LiDAR-LiDAR residuals
// and not by the joint ones); a wrong calibration moves both kinds to the
// same side. An unsupported direction is taken as held at the given value
// for the rest. All stand after all when the calibration is clearly wrong:
// the change the residuals together make (the norm of e', in the prior's
// sigmas) is at least min_change_ratio times the largest of those
// disagreements (the kinds disagree by a few tenths of the default prior's
// sigmas, several of their formal sigmas, on generated scenes too, while
// they correct a 2 degree error). Returns the directions tested, in that
// order (mutually orthogonal, whitened); the last one is where they agree,
// if they do. `offset`: e of the state's extrinsic.
std::vector<ExtrinsicCrossCheck> CrossCheckExtrinsic(const ExtrinsicObservability& observability,
                                                     const Vector6d& offset,
                                                     double significant_sigmas,
                                                     double min_change_ratio);
// What the two halves of the scans, each alone with the camera residuals,
// make of the extrinsic at the state (with_first_half, with_second_half):
// each one's Gauss-Newton estimate of e' (whitened, with the prior) on the
// refined subspace, the held directions as they are, and its covariance.
// Along the change from the calibration the whole data make (the same
// estimate from every residual; in the prior's sigmas; nothing when it is
// 0): `change`, and each half's estimate and sigma along it. Over the whole refined subspace: the chi-square of their
// difference under independent noise and its number of directions. A
// change the data make everywhere shows as two halves that agree with it;
// one made by a part of the scans, or by noise, as halves that disagree.
struct ExtrinsicHalvesComparison {
  bool compared = false;
  int split_station = -1;  // the second half: the stations from this index on
  Vector6d direction = Vector6d::Zero();  // unit vector in e along the change
  double change = 0, first = 0, second = 0, sigma_first = 0, sigma_second = 0;
  double chi_square = 0;
  int num_directions = 0;
};
ExtrinsicHalvesComparison CompareExtrinsicHalves(const ExtrinsicObservability& observability,
                                                 const Vector6d& offset);
// e of lidar_from_rig x against `given` (see ExtrinsicPrior), and back.
Vector6d ExtrinsicOffset(const Rigid3d& x, const Rigid3d& given);
Rigid3d ExtrinsicFromOffset(const Vector6d& e, const Rigid3d& given);

// A direction of e in words: its largest components, e.g. "rotation
// about x" or "translation along 0.71 y + 0.70 z".
std::string DescribeExtrinsicDirection(const Vector6d& direction);

// Refines the problem in place. Throws std::invalid_argument for bad options
// or observations referring to stations or points out of range, and when
// the fixed station is not one that is observed.
JointBundleSummary SolveJointBundle(JointBundleProblem* problem, const JointBundleOptions& options);

struct OutlierCounts {
  size_t camera = 0, lidar = 0, joint = 0, points = 0;
};

// Removes the observations beyond the thresholds, then the points left with
// fewer than min_point_observations camera observations or with rays that
// meet at less than min_triangulation_angle_deg (and their joint
// observations). Points are not renumbered: a removed point keeps its slot
// and simply has no observations left. Orders are kept.
OutlierCounts RemoveJointBundleOutliers(JointBundleProblem* problem,
                                        const JointBundleOptions& options);

}  // namespace colmap_lidar
