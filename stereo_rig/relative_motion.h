// Metric relative motion between two stereo stations (paper, section
// "Relative Motion Estimation", Fig. 4).
//
// Frames and views. A station is the left and right image of one calibrated
// stereo rig; the station's frame is its left camera's frame and the right
// camera sits at `right_from_left`. For two stations i and j the four views
// are (paper Fig. 4):
//   view 0 = "i": left  of station i, cam_from_left_i = identity
//   view 1 = "j": right of station i, cam_from_left_i = right_from_left
//   view 2 = "k": left  of station j, cam_from_left_i = left_j_from_left_i
//   view 3 = "l": right of station j, cam_from_left_i =
//                                      right_from_left * left_j_from_left_i
// A correspondence is a feature seen in 3 or 4 of these views; its view type
// is the set of views it is seen in.
//
// Method (paper: "In the case of 3-view, the points are first triangulated
// with the stereo pair and then the RANSAC+P3P algorithm is used ... In the
// case of 4-view ... triangulates the points in the two stations and then
// applies RANSAC+PCA registration ... a non-linear optimization procedure is
// used to refine the computed poses and triangulations by minimizing the
// reprojection error of inliers"):
//  1. Each correspondence is triangulated in the station that holds both of
//     its views (both stations for 4-view) from the two rays of the
//     calibrated stereo pair (midpoint of the rays). Points behind a camera or
//     with a triangulation angle below min_triangulation_angle_deg are not
//     used.
//  2. 3-view: RANSAC + P3P (OpenGV, Kneip's P3P, 4-point samples: 3 to solve,
//     1 to choose among the solutions) for the single camera of the other
//     station, inlier threshold on the angle between the observed and the
//     predicted ray, 1 - cos(atan(max_reprojection_error_px / focal)).
//     4-view: RANSAC over 3-point samples + rigid 3D-3D registration
//     (Umeyama without scale, the paper's "PCA registration") of the
//     station-i points onto the station-j points; a sample's inliers are the
//     correspondences that, triangulated from all four rays with the
//     sample's motion, reproject within max_reprojection_error_px in all four
//     views (reprojection rather than 3D distance, so that far points with a
//     large depth uncertainty are not rejected); each new best sample is
//     re-registered on its inliers while that gains inliers (LO-RANSAC).
//  3. Given the motion, every usable correspondence is triangulated from all
//     its observed rays (least-squares ray intersection, in frame left_i);
//     the inliers are those with reprojection error below
//     max_reprojection_error_px in every observed view.
//  4. If `refine`: Ceres minimises the reprojection error of the inliers in
//     all observed views over left_j_from_left_i and the inlier points
//     (Huber loss, 1 px), in two rounds; before the second the inliers are
//     selected again as in 3. with the refined motion. The residual is
//     measured in the undistorted image (normalised camera coordinates times
//     the mean focal length), exact for the pinhole models. The final
//     inliers are the refined points with reprojection error (through the
//     full camera model) below max_reprojection_error_px in every observed
//     view; median_reprojection_error_px is over their observations.
//  5. The pose is expressed as left_j_from_left_i (e.g. for "3view_ijl" the
//     P3P camera is the right camera of station j, so
//     left_j_from_left_i = right_from_left^-1 * right_j_from_left_i).
//
// Failures are reported in RelativeMotion with success = false and a
// reason; only options that fail Check() throw. They are: fewer than
// max(minimal sample, min_num_inliers) correspondences of the type ("too few
// correspondences: N < M"; the minimal sample is 4 for 3-view, 3 for
// 4-view) or usable stereo points; a non-finite pixel; an unusable rig
// (camera without mapping, wrong or non-finite parameters, zero baseline);
// degenerate geometry (the stereo points or the final inliers collinear:
// second principal extent below 1e-3 of the first); too few inliers.
//
// Results are deterministic for a given random_seed: OpenGV's sampler is
// reseeded from it (OpenGV otherwise seeds from the clock).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "colmap_ext/camera_models.h"
#include "base/rigid3.h"

namespace colmap_lidar {

// Which of the views i, j, k, l (see above) observe a correspondence.
enum class ViewType { kIJK, kIJL, kIKL, kJKL, kFourView };

// "3view_ijk", "3view_ijl", "3view_ikl", "3view_jkl", "4view". These names
// are written to CSV files; keep them exactly.
std::string ViewTypeName(ViewType type);

// Which of the views i, j, k, l (indices 0 to 3) a view type observes.
std::array<bool, 4> ViewsOf(ViewType type);

// All view types, in enum order.
const std::array<ViewType, 5>& AllViewTypes();

// The calibrated stereo rig; the rig frame is the left camera's frame.
struct StereoRig {
  Camera left;
  Camera right;
  Rigid3d right_from_left;
};

struct StationCorrespondence {
  // Index 0 = view i, 1 = j, 2 = k, 3 = l; a pixel where the feature is
  // observed, in COLMAP's convention (centre of the top-left pixel at
  // (0.5, 0.5)).
  std::array<std::optional<Eigen::Vector2d>, 4> pixels;
};

// The view type of a correspondence, or nullopt if it is seen in fewer than
// three views.
std::optional<ViewType> ViewTypeOf(const StationCorrespondence& correspondence);

struct RelativeMotionOptions {
  // Inlier threshold, pixels: reprojection error in every observed view.
  // > 0.
  double max_reprojection_error_px = 2.0;
  // Upper bound on RANSAC iterations (the adaptive stopping criterion may end
  // earlier), count. > 0.
  int max_ransac_iterations = 2000;
  // Probability of drawing at least one outlier-free sample, in (0, 1).
  double ransac_confidence = 0.9999;
  // Fewest inliers for success, count. >= 3.
  int min_num_inliers = 12;
  // Smallest angle between the two stereo rays of a triangulated point,
  // degrees. >= 0 and < 180.
  double min_triangulation_angle_deg = 0.2;
  // Jointly refine the motion and the inlier points with Ceres.
  bool refine = true;
  // Seed of the RANSAC sampling; equal seeds give equal results.
  uint64_t random_seed = 0;

  // False with a message naming the first bad field.
  bool Check(std::string* error) const;
};

struct RelativeMotion {
  bool success = false;
  // Why success is false; empty on success.
  std::string failure_reason;
  ViewType view_type = ViewType::kFourView;
  Rigid3d left_j_from_left_i;
  // Correspondences of view_type given to the estimator.
  int num_correspondences = 0;
  // Correspondences within max_reprojection_error_px in all observed views.
  int num_inliers = 0;
  // Median over all observations of the inliers, pixels.
  double median_reprojection_error_px = 0;
  // With `refine`: the covariance of left_j_from_left_i, the inverse of the
  // reprojection problem's Gauss-Newton Hessian with the inlier points
  // marginalised, scaled by the residuals' variance (sum r^2 / redundancy).
  // Twist order [translation (m); rotation (rad)] of base/rigid3.h's Log,
  // a left perturbation: true = Exp(delta) * left_j_from_left_i. None when
  // the problem has no redundancy or Ceres cannot invert it.
  std::optional<Matrix6d> covariance;
};

// Estimates left_j_from_left_i from the correspondences whose observed views
// are exactly those of `type` (the others are ignored). Throws
// std::invalid_argument if options.Check() fails.
RelativeMotion EstimateRelativeMotion(
    const StereoRig& rig, ViewType type,
    const std::vector<StationCorrespondence>& correspondences,
    const RelativeMotionOptions& options);

// The paper's choice: "we choose the type with most correspondences to solve
// the relative motion", then EstimateRelativeMotion for that type. Each
// correspondence counts for its exact view type only (a 4-view
// correspondence is not also used as 3-view: the 4-view solver already uses
// all four of its rays); ties go to the type first in enum order. If even
// that type has too few correspondences, the result is
// EstimateRelativeMotion's "too few correspondences" failure for it. Throws
// std::invalid_argument if options.Check() fails.
RelativeMotion EstimateRelativeMotionBestType(
    const StereoRig& rig,
    const std::vector<StationCorrespondence>& correspondences,
    const RelativeMotionOptions& options);

}  // namespace colmap_lidar
