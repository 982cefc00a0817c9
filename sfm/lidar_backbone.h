// The LiDAR backbone: relative motions of the stations from their scans
// alone, independent of the images, each with its covariance, and the test
// of an image motion against what they predict (docs/VALIDATION.md).
//
//   1. The chain: each usable scan registered onto the previous usable one in
//      station-name order (GICP from the previous step's motion, as the pair
//      selection chains them); a scan that does not register starts a new
//      frame.
//   2. Direct registrations: every requested station pair of one frame that
//      is not a chain step, GICP from what the chain predicts, where the
//      chain knows that within the restarts' reach. A direct
//      registration the chain contradicts (below) is left out: the chain's
//      steps are short and within GICP's reach, a far pair's may not be.
//      A registration whose restarts stopped at optima its own Hessian
//      tells apart (several optima, and the scans do not say which is the
//      motion) is ambiguous: a chain step then carries no information along
//      the offsets to them, a direct registration is left out.
//   3. The variance factor: each registration's covariance is the inverse
//      Hessian of its own alignment plus the scatter of where its restarts
//      stopped (RegisterScansWithRestarts, lidar/scan_registration.h); the
//      Hessian knows the range noise but not the scans' correlated errors
//      (the voxels' sampling, a sensor's motion during its sweep). The cycles of direct
//      edges and the chain measure how far the registrations really
//      disagree: the median of their squared Mahalanobis distances over the
//      median of chi-square with 6 degrees of freedom, when above 1, scales
//      every covariance (variance-component estimation, robust to the few
//      closures a wrong registration spoils).
//   4. A prediction: the path of least translational variance between two
//      stations (Dijkstra), its motions composed and covariances propagated.
//      The validation first sharpens the chain's steps with the image
//      motions of their own station pairs (SharpenChainWithImageMotions:
//      image odometry, for the directions the scans leave free).
//   5. The test of an image motion: its squared Mahalanobis distance to the
//      prediction under both covariances against the chi-square bound of
//      `false_rejection_rate`. Beyond it the motion contradicts the scans.
//      Within it the scans confirm the motion only where the test (the
//      prediction's and the motion's covariance) resolves every direction
//      to max_sigma_m / max_sigma_deg; where it does not (a lone wall
//      leaves the shift along it free; a far pair's image motion is known
//      to a metre) the test says which direction and decides nothing.
//
// Frames: a backbone motion is lidar_j_from_lidar_i; an image motion
// left_j_from_left_i is compared as lidar_from_rig * it * lidar_from_rig^-1.
// Covariances are 6x6 in base/rigid3.h's twist order [translation (m);
// rotation (rad)], left perturbations: true = Exp(delta) * estimate.
#pragma once

#include <iosfwd>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "base/rigid3.h"
#include "lidar/scan_registration.h"

namespace colmap_lidar {

// The covariance of lidar_from_rig in the backbone's convention from
// rig.json's kind: per-axis sigmas of the rotation (degrees, R' = Exp(w) R)
// and of the translation (m, t' = t + dt), or a 6x6 covariance of (w, dt).
Matrix6d LidarFromRigCovariance(const Rigid3d& lidar_from_rig, double sigma_rotation_deg,
                                double sigma_translation_m);
Matrix6d LidarFromRigCovariance(const Rigid3d& lidar_from_rig,
                                const Matrix6d& rotation_translation_covariance);

struct LidarBackboneOptions {
  ScanRegistrationOptions registration;  // the chain's and the direct pairs' GICP
  RegistrationRestarts restarts;         // each registration's, for its covariance
  // The probability that a correct motion (both covariances right) is
  // rejected: the test's bound is the chi-square quantile of 1 - this, with
  // 6 degrees of freedom (22.46 at 0.001). In (0, 1).
  double false_rejection_rate = 0.001;
  // A prediction confirms a motion only where the test's standard deviation
  // (the prediction's and the motion's) in every direction is at most these: an error as large as the paper's cycle-check
  // tolerance (2 degrees, 0.1 m) is then at least one sigma, and the
  // repeats that fool the images (metres, tens of degrees) are many. m and
  // degrees, positive.
  double max_sigma_m = 0.1;
  double max_sigma_deg = 2;
  // How well lidar_from_rig is known ([m; rad] left perturbation, as
  // LidarFromRigCovariance gives it): an image motion reaches the LiDAR's
  // frame through it, so its uncertainty is the test's too. The default is
  // rig.json's default sigma (1 degree, 5 cm per axis) at a zero lever arm;
  // the mapper and filter_pairs set it from rig.json.
  Matrix6d lidar_from_rig_covariance = LidarFromRigCovariance(Rigid3d(), 1.0, 0.05);
  int num_threads = -1;  // -1 = all cores
  bool Check(std::string* error) const;
};

// One LiDAR-only relative motion.
struct BackboneEdge {
  int station_i = -1, station_j = -1;
  Rigid3d lidar_j_from_lidar_i;
  Matrix6d covariance = Matrix6d::Zero();  // scaled by the variance factor
  double inlier_fraction = 0;
  bool chain = false;  // a chain step (else a direct registration)
  // A chain step whose registration's restarts stopped at optima its own
  // Hessian tells apart (one beyond the chi-square bound of
  // false_rejection_rate under the Hessian's covariance plus the backbone's
  // resolution, max_sigma_m / max_sigma_deg): the scans do not say which
  // holds the motion, so along each offset to another optimum its
  // covariance carries kUnconstrainedVariance (10 m, 10 rad along the
  // offset's line). It still places the stations of its frame.
  bool ambiguous = false;
  // A chain step sharpened by the image motion of its own station pair
  // (SharpenChainWithImageMotions): that motion's index, else -1.
  int image_motion = -1;
};

struct LidarBackbone {
  std::vector<BackboneEdge> edges;  // chain steps first, then direct edges
  std::vector<int> frame;  // by station: its chain segment, -1 when unplaced
  // By station: the lidar in its frame's world, from the chain's steps.
  std::vector<std::optional<Rigid3d>> lidar_from_world;
  double variance_factor = 1;        // step 3, applied to `edges`
  // Direct edges that closed a cycle with the chain (through no ambiguous step).
  size_t num_closures = 0;
  // Direct pairs not registered: the chain's guess for them is known only
  // beyond the restarts' reach.
  size_t num_direct_beyond_reach = 0;
  size_t num_direct_failed = 0;      // direct registrations that did not register
  size_t num_direct_ambiguous = 0;   // left out: ambiguous (as BackboneEdge::ambiguous)
  // Left out: the chain (or the sharpened chain) contradicts them.
  size_t num_direct_contradicted = 0;
  std::vector<std::string> warnings;  // one per unplaced station or broken chain
  // By station: its scan prepared for registration (empty where unusable),
  // kept for RegisterPairsBeyondReach.
  std::vector<PreparedScan> scans;
  // The direct pairs not registered because the chain's guess for them was
  // beyond the restarts' reach (step 2), and not yet tried since.
  std::vector<std::pair<int, int>> pairs_beyond_reach;
  size_t num_direct_from_image_odometry = 0;  // of those, registered and kept since
};

// The chi-square quantile: x with P(X <= x) = probability for X chi-square
// with an even number of degrees of freedom (closed form, solved by
// bisection).
double ChiSquareQuantileEvenDof(int degrees_of_freedom, double probability);

// Builds the backbone of `scans` (points in each station's LiDAR frame,
// empty where the station has no usable scan; `names` for the messages) with
// direct registrations of `pairs` (station indices). Progress to `log` when
// not null. Throws std::invalid_argument for bad options or indices.
LidarBackbone BuildLidarBackbone(const std::vector<std::vector<Eigen::Vector3d>>& scans,
                                 const std::vector<std::string>& names,
                                 const std::vector<std::pair<int, int>>& pairs,
                                 const LidarBackboneOptions& options, std::ostream* log);

struct BackbonePrediction {
  bool has_path = false;
  std::vector<int> path;  // stations from i to j
  Rigid3d lidar_j_from_lidar_i;
  Matrix6d covariance = Matrix6d::Zero();
};

// What the backbone predicts of station j from station i.
BackbonePrediction PredictMotion(const LidarBackbone& backbone, int station_i, int station_j);

// The test of one image motion against the backbone.
struct BackboneTest {
  bool tested = false;        // a prediction and a covariance of the motion existed
  // Squared Mahalanobis distance under the prediction's, the motion's and
  // the extrinsic's covariance.
  double mahalanobis_sq = 0;
  double bound = 0;           // its chi-square bound
  // The test's directions (the prediction's and the motion's covariance)
  // wider than max_sigma_m / max_sigma_deg, in
  // words ("translation along (0.00 0.99 0.05) of lidar_j: sigma 8.3 m"; no commas);
  // empty when it resolves every direction.
  std::string unconstrained;
  bool contradicts = false;   // tested and beyond the bound
  bool confirms = false;      // tested, within the bound and nothing unconstrained
  bool Decides() const { return contradicts || confirms; }
};

// An image motion carried into the LiDAR's frame, lidar_from_rig *
// left_j_from_left_i * lidar_from_rig^-1, with its covariance: the motion's
// own and the extrinsic's.
std::pair<Rigid3d, Matrix6d> ImageMotionInLidarFrame(const Rigid3d& left_j_from_left_i,
                                                     const Matrix6d& motion_covariance,
                                                     const Rigid3d& lidar_from_rig,
                                                     const Matrix6d& lidar_from_rig_covariance);

struct ImageMotion {
  int station_i = -1, station_j = -1;
  Rigid3d left_j_from_left_i;
  Matrix6d covariance = Matrix6d::Zero();  // RelativeMotion::covariance's convention
};

// Image odometry. A chain step leaves free what its scans do not fix (the
// shift along a wall seen alone); the image motion of the same two stations
// measures the step independently, and stations next to each other see the
// same surfaces from nearly the same place, where a repeat in the texture
// has the least room to fool the images. Each chain step whose station pair
// has an image motion the step does not contradict (the test below, against
// the step alone) becomes the two measurements combined by their
// information (a Gauss-Newton step from the scans' estimate). Returns, per
// motion, the edge it sharpened or -1. A motion that sharpened a step must
// be tested with that step as the scans alone measured it (its own
// measurement would otherwise confirm itself; the chain's edges keep their
// indices, the direct edges left out are after them). Then each direct edge is tested again
// against the sharpened chain, as step 2 tested it against the scans'
// chain, and leaves where it is contradicted now (num_direct_contradicted
// counts it): along a facade the scans' chain admits any shift, so a wrong
// direct registration (a corner of a box building laid on another) passed,
// and as the path of least variance it carried the predictions of far
// pairs (on building_loop.py --seed 3, 9 of the 14 correct motions the
// backbone rejected went through one such edge).
// The motions' covariances as the test takes them (scaled by
// ImageMotionVarianceFactor).
std::vector<int> SharpenChainWithImageMotions(LidarBackbone* backbone,
                                              const std::vector<ImageMotion>& motions,
                                              const Rigid3d& lidar_from_rig,
                                              const LidarBackboneOptions& options);

// Registers the pairs of `wanted` that are in backbone->pairs_beyond_reach
// from what `sharpened` (the chain sharpened by image odometry) predicts of
// them, where that prediction is within the restarts' reach: the guess from
// the images, the motion from the scans, and the restarts judging whether
// the scans fix it there (an ambiguous registration is left out, as in step
// 2). Each registration kept joins `backbone` as a direct edge (covariance
// times its variance factor); every pair tried leaves pairs_beyond_reach,
// so a second validation does not register it again. Returns how many
// joined.
size_t RegisterPairsBeyondReach(LidarBackbone* backbone, const LidarBackbone& sharpened,
                                const std::vector<std::pair<int, int>>& wanted,
                                const LidarBackboneOptions& options);

// The image motions' variance factor. A chain step and the image motion of
// the same station pair measure one motion twice, independently; their
// squared Mahalanobis distance under both covariances is chi-square with 6
// degrees of freedom when the covariances are right. The scans' covariances
// are already calibrated by their own closures (the backbone's variance
// factor); what the image motions' covariances (from their reprojection
// residuals alone) miss (a rig's scale, a calibration's bias, correlated
// feature errors) shows as the steps' distances growing beyond that. The
// factor k >= 1 that scales every image motion's covariance so that the
// median distance over the steps is chi-square(6)'s median
// (variance-component estimation, robust to the few image motions a repeat
// fooled); 1 when no step has an image motion or the median is within it.
double ImageMotionVarianceFactor(const LidarBackbone& backbone,
                                 const std::vector<ImageMotion>& motions,
                                 const Rigid3d& lidar_from_rig,
                                 const LidarBackboneOptions& options);

// What the sharpened backbone predicts of station j from station i for an
// image motion that sharpened the chain step `own_step` (its index in both
// backbones; -1 when it sharpened none): that step as the scans alone
// measured it (`scans_only`'s), every other edge as sharpened. Not the
// scans-only backbone: that still holds the direct edges the sharpened
// chain left out, and one of them on the path of least variance would
// judge a correct motion by a wrong registration.
BackbonePrediction PredictImageMotion(const LidarBackbone& sharpened,
                                      const LidarBackbone& scans_only, int own_step,
                                      int station_i, int station_j);

BackboneTest TestMotionAgainstBackbone(const BackbonePrediction& prediction,
                                       const Rigid3d& left_j_from_left_i,
                                       const Matrix6d& motion_covariance,
                                       const Rigid3d& lidar_from_rig,
                                       const LidarBackboneOptions& options);

}  // namespace colmap_lidar
