// Relative motion between two stereo stations; the method is described in
// relative_motion.h (paper, section "Relative Motion Estimation").
#include "stereo_rig/relative_motion.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <random>
#include <stdexcept>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <ceres/ceres.h>
#include <opengv/absolute_pose/CentralAbsoluteAdapter.hpp>
#include <opengv/sac/Ransac.hpp>
#include <opengv/sac_problems/absolute_pose/AbsolutePoseSacProblem.hpp>

#include "base/rays.h"
#include "stereo_rig/residuals.h"

namespace colmap_lidar {
namespace {

constexpr int kNumViews = 4;
// OpenGV's RANSAC + Kneip P3P draws 4 points: 3 to solve, 1 to choose among
// the up to 4 solutions.
constexpr int kP3PSampleSize = 4;
// Rigid 3D-3D registration needs 3 non-collinear points.
constexpr int kRegistrationSampleSize = 3;
// Point sets whose second principal extent is below this fraction of the
// first are treated as collinear.
constexpr double kMinCollinearityRatio = 1e-3;
// Huber loss scale of the refinement, pixels.
constexpr double kHuberLossPx = 1.0;
// Rounds of refinement (each after re-selecting the inliers).
constexpr int kNumRefinementRounds = 2;


int MinNumCorrespondences(ViewType type, const RelativeMotionOptions& options) {
  const int sample_size =
      type == ViewType::kFourView ? kRegistrationSampleSize : kP3PSampleSize;
  return std::max(sample_size, options.min_num_inliers);
}

const Camera& CameraOfView(const StereoRig& rig, int view) {
  return view % 2 == 0 ? rig.left : rig.right;
}

// cam_from_left of the view's own station: identity for a left view (i, k),
// right_from_left for a right view (j, l).
Rigid3d CamFromStationLeft(const Rigid3d& right_from_left, int view) {
  return view % 2 == 0 ? Rigid3d() : right_from_left;
}

// cam_from_left_i of each view (see the table in relative_motion.h).
Rigid3d CamFromLeftI(const Rigid3d& right_from_left,
                     const Rigid3d& left_j_from_left_i, int view) {
  const Rigid3d cam_from_station_left =
      CamFromStationLeft(right_from_left, view);
  return view < 2 ? cam_from_station_left
                  : cam_from_station_left * left_j_from_left_i;
}

// Pixel error of `point_in_frame` seen by `camera` at `cam_from_frame`;
// infinite for a point not in front of the camera.
double ReprojectionError(const Camera& camera, const Rigid3d& cam_from_frame,
                         const Eigen::Vector3d& point_in_frame,
                         const Eigen::Vector2d& pixel) {
  const Eigen::Vector3d point_in_cam = cam_from_frame * point_in_frame;
  if (!(point_in_cam.z() > 0)) return std::numeric_limits<double>::infinity();
  const double error =
      (camera.ImgFromCam(point_in_cam.hnormalized()) - pixel).norm();
  return std::isfinite(error) ? error : std::numeric_limits<double>::infinity();
}

// True if the points span (almost) no more than a line: the second singular
// value of the centred points is below kMinCollinearityRatio times the first.
bool AreCollinear(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 3) return true;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3Xd centred(3, points.size());
  for (size_t n = 0; n < points.size(); ++n) centred.col(n) = points[n] - mean;
  const Eigen::Vector3d singular_values =
      Eigen::JacobiSVD<Eigen::Matrix3Xd>(centred).singularValues();
  return !(singular_values(1) > kMinCollinearityRatio * singular_values(0));
}

// One correspondence of the requested type, with its unit bearing vectors
// (camera frames) in the observed views.
struct Track {
  std::array<std::optional<Eigen::Vector2d>, kNumViews> pixels;
  std::array<Eigen::Vector3d, kNumViews> bearings;
};

// Rig errors that make estimation impossible, or nullopt.
std::optional<std::string> RigError(const StereoRig& rig) {
  for (const Camera* camera : {&rig.left, &rig.right}) {
    const std::string name = camera == &rig.left ? "left" : "right";
    if (!CameraModelHasMapping(camera->model_id)) {
      return "invalid rig: the " + name + " camera model has no mapping";
    }
    if (static_cast<int>(camera->params.size()) !=
        CameraModelNumParams(camera->model_id)) {
      return "invalid rig: the " + name + " camera has " +
             std::to_string(camera->params.size()) + " parameters, expected " +
             std::to_string(CameraModelNumParams(camera->model_id));
    }
    for (double param : camera->params) {
      if (!std::isfinite(param)) {
        return "invalid rig: non-finite " + name + " camera parameter";
      }
    }
    if (!(camera->MeanFocalLength() > 0)) {
      return "invalid rig: non-positive " + name + " focal length";
    }
  }
  if (!rig.right_from_left.rotation.coeffs().allFinite() ||
      !rig.right_from_left.translation.allFinite() ||
      !(rig.right_from_left.rotation.norm() > 0)) {
    return std::string("invalid rig: non-finite right_from_left");
  }
  if (!(rig.right_from_left.translation.norm() > 0)) {
    return std::string("invalid rig: zero stereo baseline");
  }
  return std::nullopt;
}

// Seeds OpenGV's RANSAC sampling. SampleConsensusProblem seeds its
// std::mt19937 from the clock (or with a constant) and samples through a
// std::function bound to a copy of it, so both are replaced.
template <typename Problem>
void SeedOpenGvProblem(uint64_t seed, Problem* problem) {
  std::seed_seq seed_sequence{static_cast<uint32_t>(seed),
                              static_cast<uint32_t>(seed >> 32)};
  problem->rng_alg_.seed(seed_sequence);
  problem->rng_gen_ = std::make_shared<std::function<int()>>(
      std::bind(*problem->rng_dist_, problem->rng_alg_));
}

// 3-view RANSAC + P3P (OpenGV). `points` are in the frame of the station
// with two views, `bearings` in the single camera of the other station.
// Returns single_cam_from_station, or nullopt if RANSAC finds no model.
std::optional<Rigid3d> RansacP3P(const std::vector<Eigen::Vector3d>& points,
                                 const std::vector<Eigen::Vector3d>& bearings,
                                 double focal_length,
                                 const RelativeMotionOptions& options) {
  using Problem =
      opengv::sac_problems::absolute_pose::AbsolutePoseSacProblem;
  opengv::points_t gv_points(points.begin(), points.end());
  opengv::bearingVectors_t gv_bearings(bearings.begin(), bearings.end());
  opengv::absolute_pose::CentralAbsoluteAdapter adapter(gv_bearings,
                                                        gv_points);
  auto problem = std::make_shared<Problem>(adapter, Problem::KNEIP,
                                           /*randomSeed=*/false);
  SeedOpenGvProblem(options.random_seed, problem.get());
  // OpenGV scores 1 - cos(angle between observed and predicted bearing).
  const double threshold =
      1.0 - std::cos(std::atan(options.max_reprojection_error_px / focal_length));
  opengv::sac::Ransac<Problem> ransac(options.max_ransac_iterations, threshold,
                                      options.ransac_confidence);
  ransac.sac_model_ = problem;
  if (!ransac.computeModel()) return std::nullopt;
  // OpenGV's model is [R | t] with R = station_from_cam rotation and t the
  // camera centre in the station frame.
  const opengv::transformation_t& model = ransac.model_coefficients_;
  if (!model.allFinite()) return std::nullopt;
  const Eigen::Matrix3d cam_from_station_rotation =
      model.leftCols<3>().transpose();
  Matrix3x4d cam_from_station;
  cam_from_station << cam_from_station_rotation,
      -cam_from_station_rotation * model.col(3);
  return Rigid3d::FromMatrix(cam_from_station);
}

struct Evaluation {
  std::vector<int> inliers;  // indices into the tracks
  std::vector<double> inlier_errors_px;
};

// Inliers: reprojection error below the threshold in every observed view.
Evaluation Evaluate(const StereoRig& rig, const Rigid3d& left_j_from_left_i,
                    const std::vector<Track>& tracks,
                    const std::vector<std::optional<Eigen::Vector3d>>& points,
                    double max_error_px) {
  Evaluation evaluation;
  std::array<Rigid3d, kNumViews> cam_from_left_i;
  for (int view = 0; view < kNumViews; ++view) {
    cam_from_left_i[view] =
        CamFromLeftI(rig.right_from_left, left_j_from_left_i, view);
  }
  for (size_t n = 0; n < tracks.size(); ++n) {
    if (!points[n]) continue;
    std::vector<double> errors;
    for (int view = 0; view < kNumViews; ++view) {
      if (!tracks[n].pixels[view]) continue;
      errors.push_back(ReprojectionError(CameraOfView(rig, view),
                                         cam_from_left_i[view], *points[n],
                                         *tracks[n].pixels[view]));
    }
    if (*std::max_element(errors.begin(), errors.end()) < max_error_px) {
      evaluation.inliers.push_back(static_cast<int>(n));
      evaluation.inlier_errors_px.insert(evaluation.inlier_errors_px.end(),
                                         errors.begin(), errors.end());
    }
  }
  return evaluation;
}

// Triangulates every track from all its observed rays given the motion, in
// frame left_i; nullopt where TriangulateRays rejects the point.
std::vector<std::optional<Eigen::Vector3d>> TriangulateTracks(
    const StereoRig& rig, const Rigid3d& left_j_from_left_i,
    const std::vector<Track>& tracks, double min_angle_deg) {
  std::vector<std::optional<Eigen::Vector3d>> points;
  for (const Track& track : tracks) {
    std::vector<Ray> rays;
    for (int view = 0; view < kNumViews; ++view) {
      if (!track.pixels[view]) continue;
      rays.push_back(
          RayOf(CamFromLeftI(rig.right_from_left, left_j_from_left_i, view),
                track.bearings[view]));
    }
    points.push_back(TriangulateRays(rays, min_angle_deg));
  }
  return points;
}

Rigid3d RegisterPoints(const std::vector<Eigen::Vector3d>& source,
                       const std::vector<Eigen::Vector3d>& target,
                       const std::vector<int>& indices) {
  Eigen::Matrix3Xd src(3, indices.size());
  Eigen::Matrix3Xd dst(3, indices.size());
  for (size_t n = 0; n < indices.size(); ++n) {
    src.col(n) = source[indices[n]];
    dst.col(n) = target[indices[n]];
  }
  const Eigen::Matrix4d target_from_source =
      Eigen::umeyama(src, dst, /*with_scaling=*/false);
  return Rigid3d::FromMatrix(target_from_source.topRows<3>());
}

// 4-view RANSAC + rigid registration (Umeyama, the paper's "PCA
// registration") of the station-i points onto the station-j points.
// A sample's inliers are the correspondences that, triangulated from all
// four rays given the sample's motion, reproject within
// max_reprojection_error_px in all four views (reprojection rather than 3D
// distance, so that far points with a large depth uncertainty are not
// rejected). Each new best sample is re-estimated on its inliers. Returns
// left_j_from_left_i, or nullopt.
std::optional<Rigid3d> RansacRegistration(
    const StereoRig& rig, const std::vector<Track>& tracks,
    const std::vector<Eigen::Vector3d>& points_in_i,
    const std::vector<Eigen::Vector3d>& points_in_j,
    const RelativeMotionOptions& options) {
  const int num_points = static_cast<int>(tracks.size());
  const auto inliers_of = [&](const Rigid3d& left_j_from_left_i) {
    return Evaluate(rig, left_j_from_left_i, tracks,
                    TriangulateTracks(rig, left_j_from_left_i, tracks,
                                      options.min_triangulation_angle_deg),
                    options.max_reprojection_error_px)
        .inliers;
  };

  // Re-registers on the inliers while that gains inliers (the local
  // optimisation of LO-RANSAC: minimal samples of noisy stereo points are
  // often too inaccurate for the reprojection test on their own).
  const auto polish = [&](Rigid3d* motion, std::vector<int>* inliers) {
    while (static_cast<int>(inliers->size()) >= kRegistrationSampleSize) {
      const Rigid3d refit = RegisterPoints(points_in_i, points_in_j, *inliers);
      std::vector<int> refit_inliers = inliers_of(refit);
      if (refit_inliers.size() <= inliers->size()) break;
      *motion = refit;
      *inliers = std::move(refit_inliers);
    }
  };

  std::mt19937_64 rng(options.random_seed);
  std::uniform_int_distribution<int> pick(0, num_points - 1);
  Rigid3d best_motion;
  std::vector<int> best_inliers;
  int num_iterations = options.max_ransac_iterations;
  for (int iteration = 0; iteration < num_iterations; ++iteration) {
    std::vector<int> sample;
    while (static_cast<int>(sample.size()) < kRegistrationSampleSize) {
      const int n = pick(rng);
      if (std::find(sample.begin(), sample.end(), n) == sample.end()) {
        sample.push_back(n);
      }
    }
    if (AreCollinear({points_in_i[sample[0]], points_in_i[sample[1]],
                      points_in_i[sample[2]]})) {
      continue;
    }
    Rigid3d motion = RegisterPoints(points_in_i, points_in_j, sample);
    std::vector<int> inliers = inliers_of(motion);
    if (inliers.size() <= best_inliers.size()) continue;
    polish(&motion, &inliers);
    best_motion = motion;
    best_inliers = std::move(inliers);
    // Adaptive stopping: k = log(1 - p) / log(1 - w^3).
    const double inlier_ratio =
        static_cast<double>(best_inliers.size()) / num_points;
    const double no_good_sample = std::clamp(
        1.0 - std::pow(inlier_ratio, kRegistrationSampleSize),
        std::numeric_limits<double>::epsilon(),
        1.0 - std::numeric_limits<double>::epsilon());
    const double required = std::ceil(
        std::log(1.0 - options.ransac_confidence) / std::log(no_good_sample));
    num_iterations = static_cast<int>(
        std::min<double>(options.max_ransac_iterations, required));
  }
  if (static_cast<int>(best_inliers.size()) < kRegistrationSampleSize) {
    return std::nullopt;
  }
  return best_motion;
}

// Jointly refines left_j_from_left_i and the points (frame left_i) by
// minimising the reprojection error in all observed views (Huber loss).
// False if Ceres gives no usable solution.
bool Refine(const StereoRig& rig, const std::vector<Track>& tracks,
            Rigid3d* left_j_from_left_i,
            std::vector<Eigen::Vector3d>* points_in_left_i) {
  Eigen::Quaterniond rotation = left_j_from_left_i->rotation.normalized();
  Eigen::Vector3d translation = left_j_from_left_i->translation;
  Eigen::Quaterniond identity_rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d zero_translation = Eigen::Vector3d::Zero();
  ceres::Problem problem;
  for (size_t n = 0; n < tracks.size(); ++n) {
    for (int view = 0; view < kNumViews; ++view) {
      if (!tracks[n].pixels[view]) continue;
      const Eigen::Vector2d observation = tracks[n].bearings[view].hnormalized();
      const double focal_length = CameraOfView(rig, view).MeanFocalLength();
      const Rigid3d cam_from_station_left =
          CamFromStationLeft(rig.right_from_left, view);
      // Views of station i see the point from its own frame: the rig pose
      // is the identity there, held constant.
      double* rig_q = view < 2 ? identity_rotation.coeffs().data() : rotation.coeffs().data();
      double* rig_t = view < 2 ? zero_translation.data() : translation.data();
      problem.AddResidualBlock(
          new ReprojectionCost(cam_from_station_left, observation, focal_length, 1.0),
          new ceres::HuberLoss(kHuberLossPx), rig_q, rig_t, (*points_in_left_i)[n].data());
    }
  }
  if (problem.HasParameterBlock(zero_translation.data())) {
    problem.SetParameterBlockConstant(identity_rotation.coeffs().data());
    problem.SetParameterBlockConstant(zero_translation.data());
  }
  problem.SetManifold(rotation.coeffs().data(),
                      new ceres::EigenQuaternionManifold());
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  solver_options.max_num_iterations = 100;
  solver_options.function_tolerance = 1e-12;
  solver_options.gradient_tolerance = 1e-14;
  solver_options.parameter_tolerance = 1e-12;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  if (!summary.IsSolutionUsable() || !rotation.coeffs().allFinite() ||
      !translation.allFinite()) {
    return false;
  }
  *left_j_from_left_i = Rigid3d(rotation.normalized(), translation);
  return true;
}

// The covariance of left_j_from_left_i after the refinement (see
// RelativeMotion::covariance): the reprojection problem of Refine without its
// loss, the points marginalised by Ceres, scaled by the residuals' variance.
// Ceres' quaternion tangent delta turns by 2 |delta| about delta, as a left
// factor: R' = Exp(2 delta) R, t' = t + dt. Under the left perturbation
// Exp([rho; omega]) T that is omega = 2 delta, rho = dt - omega x t.
std::optional<Matrix6d> MotionCovariance(const StereoRig& rig, const std::vector<Track>& tracks,
                                         const Rigid3d& left_j_from_left_i,
                                         std::vector<Eigen::Vector3d> points_in_left_i) {
  Eigen::Quaterniond rotation = left_j_from_left_i.rotation.normalized();
  Eigen::Vector3d translation = left_j_from_left_i.translation;
  Eigen::Quaterniond identity_rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d zero_translation = Eigen::Vector3d::Zero();
  ceres::Problem problem;
  int num_residuals = 0;
  for (size_t n = 0; n < tracks.size(); ++n) {
    for (int view = 0; view < kNumViews; ++view) {
      if (!tracks[n].pixels[view]) continue;
      double* rig_q = view < 2 ? identity_rotation.coeffs().data() : rotation.coeffs().data();
      double* rig_t = view < 2 ? zero_translation.data() : translation.data();
      problem.AddResidualBlock(
          new ReprojectionCost(CamFromStationLeft(rig.right_from_left, view),
                               tracks[n].bearings[view].hnormalized(),
                               CameraOfView(rig, view).MeanFocalLength(), 1.0),
          nullptr, rig_q, rig_t, points_in_left_i[n].data());
      num_residuals += 2;
    }
  }
  if (!problem.HasParameterBlock(rotation.coeffs().data())) return std::nullopt;
  if (problem.HasParameterBlock(zero_translation.data())) {
    problem.SetParameterBlockConstant(identity_rotation.coeffs().data());
    problem.SetParameterBlockConstant(zero_translation.data());
  }
  problem.SetManifold(rotation.coeffs().data(), new ceres::EigenQuaternionManifold());
  const int redundancy = num_residuals - 6 - 3 * static_cast<int>(tracks.size());
  if (redundancy <= 0) return std::nullopt;
  double cost = 0;
  problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
  const double sigma_sq = 2 * cost / redundancy;
  ceres::Covariance::Options covariance_options;
  covariance_options.num_threads = 1;
  ceres::Covariance covariance(covariance_options);
  const double* q = rotation.coeffs().data();
  const double* t = translation.data();
  const std::vector<std::pair<const double*, const double*>> blocks = {{q, q}, {q, t}, {t, t}};
  if (!covariance.Compute(blocks, &problem)) return std::nullopt;
  Matrix6d tangent;  // [delta (3); dt (3)]
  if (!covariance.GetCovarianceMatrixInTangentSpace({q, t}, tangent.data())) return std::nullopt;
  tangent = tangent.transpose().eval();  // Ceres writes row-major
  Matrix6d to_twist = Matrix6d::Zero();  // [rho; omega] from [delta; dt]
  to_twist.topLeftCorner<3, 3>() = 2 * CrossProductMatrix(translation);
  to_twist.topRightCorner<3, 3>() = Eigen::Matrix3d::Identity();
  to_twist.bottomLeftCorner<3, 3>() = 2 * Eigen::Matrix3d::Identity();
  const Matrix6d result = sigma_sq * to_twist * tangent * to_twist.transpose();
  if (!result.allFinite()) return std::nullopt;
  return result;
}

double Median(std::vector<double> values) {
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  if (values.size() % 2 == 1) return values[mid];
  const double upper = values[mid];
  return (*std::max_element(values.begin(), values.begin() + mid) + upper) / 2;
}

RelativeMotion Failure(RelativeMotion result, const std::string& reason) {
  result.success = false;
  result.failure_reason = reason;
  return result;
}

// The tracks of the selected correspondences with their unit bearings;
// the error when a pixel is not finite.
std::optional<std::string> TracksOf(const StereoRig& unit_rig, ViewType type,
                                    const std::vector<const StationCorrespondence*>& selected,
                                    std::vector<Track>* tracks) {
  for (size_t n = 0; n < selected.size(); ++n) {
    Track track;
    track.pixels = selected[n]->pixels;
    for (int view = 0; view < kNumViews; ++view) {
      if (!track.pixels[view]) continue;
      if (!track.pixels[view]->allFinite()) {
        return "non-finite pixel in correspondence " + std::to_string(n) + " of type " +
               ViewTypeName(type) + ", view " + std::to_string(view);
      }
      track.bearings[view] = CameraOfView(unit_rig, view)
                                 .CamFromImg(*track.pixels[view])
                                 .homogeneous()
                                 .normalized();
    }
    tracks->push_back(track);
  }
  return std::nullopt;
}

// Step 1: the tracks whose points triangulate in the station(s) holding both
// views, each point in that station's left frame.
struct StereoPoints {
  std::vector<Track> usable_tracks;
  std::vector<Eigen::Vector3d> points_in_i, points_in_j;
};

StereoPoints TriangulateInStations(const StereoRig& unit_rig, const std::array<bool, 4>& views,
                                   const std::vector<Track>& tracks, double min_angle_deg) {
  const bool station_i_stereo = views[0] && views[1];
  const bool station_j_stereo = views[2] && views[3];
  const auto triangulate_in_station = [&](const Track& track, int left_view) {
    return TriangulateRays(
        {RayOf(Rigid3d(), track.bearings[left_view]),
         RayOf(unit_rig.right_from_left, track.bearings[left_view + 1])},
        min_angle_deg);
  };
  StereoPoints stereo;
  for (const Track& track : tracks) {
    std::optional<Eigen::Vector3d> point_in_i;
    std::optional<Eigen::Vector3d> point_in_j;
    if (station_i_stereo) {
      point_in_i = triangulate_in_station(track, 0);
      if (!point_in_i) continue;
    }
    if (station_j_stereo) {
      point_in_j = triangulate_in_station(track, 2);
      if (!point_in_j) continue;
    }
    stereo.usable_tracks.push_back(track);
    if (point_in_i) stereo.points_in_i.push_back(*point_in_i);
    if (point_in_j) stereo.points_in_j.push_back(*point_in_j);
  }
  return stereo;
}

// Step 2: RANSAC for the motion, 3D-3D registration for 4-view tracks, P3P
// of the other station's single view for 3-view ones.
std::optional<Rigid3d> RansacMotion(const StereoRig& unit_rig, ViewType type,
                                    const std::array<bool, 4>& views, const StereoPoints& stereo,
                                    const RelativeMotionOptions& options) {
  if (type == ViewType::kFourView) {
    return RansacRegistration(unit_rig, stereo.usable_tracks, stereo.points_in_i,
                              stereo.points_in_j, options);
  }
  const bool station_i_stereo = views[0] && views[1];
  // The single view of the other station.
  int single_view = 0;
  while (!views[single_view] || (station_i_stereo ? single_view < 2 : single_view >= 2)) {
    ++single_view;
  }
  std::vector<Eigen::Vector3d> bearings;
  for (const Track& track : stereo.usable_tracks) bearings.push_back(track.bearings[single_view]);
  const Camera& single_camera = CameraOfView(unit_rig, single_view);
  const std::optional<Rigid3d> cam_from_station =
      RansacP3P(station_i_stereo ? stereo.points_in_i : stereo.points_in_j, bearings,
                single_camera.MeanFocalLength(), options);
  if (!cam_from_station) return std::nullopt;
  // cam_from_station = cam_from_left_of_its_station * (left_j_from_left_i
  // or its inverse); see the view table in relative_motion.h.
  const Rigid3d station_left_from_cam_station =
      CamFromStationLeft(unit_rig.right_from_left, single_view).Inverse() * *cam_from_station;
  return station_i_stereo ? station_left_from_cam_station
                          : station_left_from_cam_station.Inverse();
}

// Steps 3 and 4: every usable track triangulated from all its rays at the
// motion, its inliers, then the joint refinement of the motion and the inlier
// points; before each further round the inliers are selected again among all
// usable tracks, triangulated with the refined motion. The failure's reason,
// or nullopt with the refined motion, the final evaluation, its points and
// their tracks.
std::optional<std::string> RefineWithInliers(const StereoRig& unit_rig,
                                             const std::vector<Track>& usable_tracks,
                                             const RelativeMotionOptions& options,
                                             Rigid3d* left_j_from_left_i, Evaluation* evaluation,
                                             std::vector<Eigen::Vector3d>* inlier_points,
                                             std::vector<Track>* final_tracks) {
  std::vector<std::optional<Eigen::Vector3d>> points = TriangulateTracks(
      unit_rig, *left_j_from_left_i, usable_tracks, options.min_triangulation_angle_deg);
  *evaluation = Evaluate(unit_rig, *left_j_from_left_i, usable_tracks, points,
                         options.max_reprojection_error_px);
  if (static_cast<int>(evaluation->inliers.size()) < options.min_num_inliers) {
    return "RANSAC found too few inliers: " + std::to_string(evaluation->inliers.size()) + " < " +
           std::to_string(options.min_num_inliers);
  }
  std::vector<Track> inlier_tracks;
  const auto take_inliers = [&]() {
    inlier_tracks.clear();
    inlier_points->clear();
    for (int n : evaluation->inliers) {
      inlier_tracks.push_back(usable_tracks[n]);
      inlier_points->push_back(*points[n]);
    }
  };
  take_inliers();
  if (!options.refine) {
    *final_tracks = inlier_tracks;
    return std::nullopt;
  }
  for (int round = 0; round < kNumRefinementRounds; ++round) {
    if (round > 0) {
      points = TriangulateTracks(unit_rig, *left_j_from_left_i, usable_tracks,
                                 options.min_triangulation_angle_deg);
      *evaluation = Evaluate(unit_rig, *left_j_from_left_i, usable_tracks, points,
                             options.max_reprojection_error_px);
      if (static_cast<int>(evaluation->inliers.size()) < options.min_num_inliers) {
        break;  // keep the previous round's refined inliers
      }
      take_inliers();
    }
    if (!Refine(unit_rig, inlier_tracks, left_j_from_left_i, inlier_points)) {
      return std::string("refinement failed");
    }
  }
  *evaluation = Evaluate(
      unit_rig, *left_j_from_left_i, inlier_tracks,
      std::vector<std::optional<Eigen::Vector3d>>(inlier_points->begin(), inlier_points->end()),
      options.max_reprojection_error_px);
  if (static_cast<int>(evaluation->inliers.size()) < options.min_num_inliers) {
    return "too few inliers after refinement: " + std::to_string(evaluation->inliers.size()) +
           " < " + std::to_string(options.min_num_inliers);
  }
  std::vector<Eigen::Vector3d> final_points;
  final_tracks->clear();
  for (int n : evaluation->inliers) {
    final_points.push_back((*inlier_points)[n]);
    final_tracks->push_back(inlier_tracks[n]);
  }
  *inlier_points = std::move(final_points);
  return std::nullopt;
}

}  // namespace

std::array<bool, 4> ViewsOf(ViewType type) {
  switch (type) {
    case ViewType::kIJK: return {true, true, true, false};
    case ViewType::kIJL: return {true, true, false, true};
    case ViewType::kIKL: return {true, false, true, true};
    case ViewType::kJKL: return {false, true, true, true};
    case ViewType::kFourView: return {true, true, true, true};
  }
  throw std::invalid_argument("unknown view type");
}

std::string ViewTypeName(ViewType type) {
  switch (type) {
    case ViewType::kIJK: return "3view_ijk";
    case ViewType::kIJL: return "3view_ijl";
    case ViewType::kIKL: return "3view_ikl";
    case ViewType::kJKL: return "3view_jkl";
    case ViewType::kFourView: return "4view";
  }
  throw std::invalid_argument("unknown view type");
}

const std::array<ViewType, 5>& AllViewTypes() {
  static const std::array<ViewType, 5> types = {
      ViewType::kIJK, ViewType::kIJL, ViewType::kIKL, ViewType::kJKL,
      ViewType::kFourView};
  return types;
}

std::optional<ViewType> ViewTypeOf(const StationCorrespondence& correspondence) {
  for (ViewType type : AllViewTypes()) {
    const std::array<bool, 4> views = ViewsOf(type);
    bool match = true;
    for (int view = 0; view < kNumViews; ++view) {
      match = match && views[view] == correspondence.pixels[view].has_value();
    }
    if (match) return type;
  }
  return std::nullopt;
}

bool RelativeMotionOptions::Check(std::string* error) const {
  const auto fail = [error](const std::string& message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (!(max_reprojection_error_px > 0) ||
      !std::isfinite(max_reprojection_error_px)) {
    return fail("max_reprojection_error_px must be positive and finite");
  }
  if (max_ransac_iterations <= 0) {
    return fail("max_ransac_iterations must be positive");
  }
  if (!(ransac_confidence > 0 && ransac_confidence < 1)) {
    return fail("ransac_confidence must be in (0, 1)");
  }
  if (min_num_inliers < kRegistrationSampleSize) {
    return fail("min_num_inliers must be at least 3");
  }
  if (!(min_triangulation_angle_deg >= 0 && min_triangulation_angle_deg < 180)) {
    return fail("min_triangulation_angle_deg must be in [0, 180)");
  }
  return true;
}

RelativeMotion EstimateRelativeMotion(
    const StereoRig& rig, ViewType type,
    const std::vector<StationCorrespondence>& correspondences,
    const RelativeMotionOptions& options) {
  std::string options_error;
  if (!options.Check(&options_error)) {
    throw std::invalid_argument("RelativeMotionOptions: " + options_error);
  }
  RelativeMotion result;
  result.view_type = type;

  std::vector<const StationCorrespondence*> selected;
  for (const StationCorrespondence& correspondence : correspondences) {
    if (ViewTypeOf(correspondence) == type) selected.push_back(&correspondence);
  }
  result.num_correspondences = static_cast<int>(selected.size());
  const int min_num_correspondences = MinNumCorrespondences(type, options);
  if (result.num_correspondences < min_num_correspondences) {
    return Failure(result, "too few correspondences: " +
                               std::to_string(result.num_correspondences) +
                               " < " + std::to_string(min_num_correspondences));
  }
  if (const std::optional<std::string> rig_error = RigError(rig)) {
    return Failure(result, *rig_error);
  }
  StereoRig unit_rig = rig;
  unit_rig.right_from_left.rotation.normalize();
  std::vector<Track> tracks;
  if (const std::optional<std::string> error = TracksOf(unit_rig, type, selected, &tracks)) {
    return Failure(result, *error);
  }

  // 1. Stereo triangulation in the station(s) holding both views.
  const std::array<bool, 4> views = ViewsOf(type);
  const StereoPoints stereo =
      TriangulateInStations(unit_rig, views, tracks, options.min_triangulation_angle_deg);
  const int num_usable = static_cast<int>(stereo.usable_tracks.size());
  if (num_usable < min_num_correspondences) {
    return Failure(result, "too few triangulated correspondences: " +
                               std::to_string(num_usable) + " < " +
                               std::to_string(min_num_correspondences) +
                               " (points behind a camera or with a small "
                               "triangulation angle)");
  }
  if ((views[0] && views[1] && AreCollinear(stereo.points_in_i)) ||
      (views[2] && views[3] && AreCollinear(stereo.points_in_j))) {
    return Failure(result,
                   "degenerate geometry: the triangulated points are collinear");
  }

  // 2. RANSAC for the motion.
  std::optional<Rigid3d> left_j_from_left_i = RansacMotion(unit_rig, type, views, stereo, options);
  if (!left_j_from_left_i) {
    return Failure(result, "RANSAC found no motion model");
  }

  // 3, 4. Inliers and the joint refinement of the motion and their points.
  Evaluation evaluation;
  std::vector<Eigen::Vector3d> inlier_points;
  std::vector<Track> inlier_tracks;
  if (const std::optional<std::string> error =
          RefineWithInliers(unit_rig, stereo.usable_tracks, options, &*left_j_from_left_i,
                            &evaluation, &inlier_points, &inlier_tracks)) {
    return Failure(result, *error);
  }
  if (AreCollinear(inlier_points)) {
    return Failure(result, "degenerate geometry: the inlier points are collinear");
  }

  result.success = true;
  result.left_j_from_left_i = *left_j_from_left_i;
  if (options.refine) {
    result.covariance =
        MotionCovariance(unit_rig, inlier_tracks, *left_j_from_left_i, inlier_points);
  }
  result.num_inliers = static_cast<int>(evaluation.inliers.size());
  result.median_reprojection_error_px = Median(evaluation.inlier_errors_px);
  return result;
}

RelativeMotion EstimateRelativeMotionBestType(
    const StereoRig& rig,
    const std::vector<StationCorrespondence>& correspondences,
    const RelativeMotionOptions& options) {
  std::array<int, 5> counts{};
  for (const StationCorrespondence& correspondence : correspondences) {
    if (const std::optional<ViewType> type = ViewTypeOf(correspondence)) {
      ++counts[static_cast<int>(*type)];
    }
  }
  const int best = static_cast<int>(
      std::max_element(counts.begin(), counts.end()) - counts.begin());
  return EstimateRelativeMotion(rig, AllViewTypes()[best], correspondences,
                                options);
}

}  // namespace colmap_lidar
