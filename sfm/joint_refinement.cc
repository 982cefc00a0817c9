#include "sfm/joint_refinement.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <limits>
#include <optional>
#include <ostream>
#include <set>

#include "base/parallel.h"

namespace colmap_lidar {

bool JointRefinementOptions::Check(std::string* error) const {
  if (!bundle.Check(error)) return false;
  auto fail = [error](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!(key_point_spacing > 0)) return fail("joint refinement: key_point_spacing must be positive");
  if (!(max_station_distance > 0)) {
    return fail("joint refinement: max_station_distance must be positive");
  }
  if (max_neighbour_stations < 1) {
    return fail("joint refinement: max_neighbour_stations must be at least 1");
  }
  if (!(max_association_distance > 0)) {
    return fail("joint refinement: max_association_distance must be positive");
  }
  if (max_joint_stations_per_point < 0) {
    return fail("joint refinement: max_joint_stations_per_point must not be negative");
  }
  if (max_num_rounds < 1) return fail("joint refinement: max_num_rounds must be at least 1");
  if (!(min_right_turn_px >= 0)) {
    return fail("joint refinement: min_right_turn_px must not be negative");
  }
  if (!(min_extrinsic_information_ratio >= 0) || !std::isfinite(min_extrinsic_information_ratio)) {
    return fail("joint refinement: min_extrinsic_information_ratio must be a number >= 0");
  }
  if (!(max_extrinsic_change_sigmas > 0)) {
    return fail("joint refinement: max_extrinsic_change_sigmas must be positive");
  }
  if (!(extrinsic_cross_check_sigmas >= 0)) {
    return fail("joint refinement: extrinsic_cross_check_sigmas must not be negative");
  }
  if (!(max_hold_camera_rms_increase >= 0)) {
    return fail("joint refinement: max_hold_camera_rms_increase must be a number >= 0");
  }
  if (!(max_solve_camera_median_increase >= 0)) {
    return fail("joint refinement: max_solve_camera_median_increase must be a number >= 0");
  }
  if (!(min_extrinsic_fit_gain >= 0 && min_extrinsic_fit_gain < 1)) {
    return fail("joint refinement: min_extrinsic_fit_gain must be in [0, 1)");
  }
  if (!(min_extrinsic_fit_gain_to_release_holds >= 0 &&
        min_extrinsic_fit_gain_to_release_holds < 1)) {
    return fail("joint refinement: min_extrinsic_fit_gain_to_release_holds must be in [0, 1)");
  }
  if (!(min_extrinsic_change_over_disagreement >= 0)) {
    return fail("joint refinement: min_extrinsic_change_over_disagreement must not be negative");
  }
  if (!(min_relative_cost_change >= 0)) {
    return fail("joint refinement: min_relative_cost_change must not be negative");
  }
  if (!(min_extrinsic_step_m >= 0) || !(min_extrinsic_step_deg >= 0)) {
    return fail("joint refinement: min_extrinsic_step_m and min_extrinsic_step_deg must not be "
                "negative");
  }
  if (!(coarse_function_tolerance > 0 && coarse_function_tolerance < 1)) {
    return fail("joint refinement: coarse_function_tolerance must be in (0, 1)");
  }
  return true;
}

namespace {

Rigid3d LidarFromWorld(const JointBundleProblem& problem, int station) {
  return problem.lidar_from_rig * problem.rig_from_world[static_cast<size_t>(station)];
}

}  // namespace

std::vector<std::vector<ScanPlanes::KeyPoint>> SampleScanKeyPoints(
    const std::vector<const ScanPlanes*>& planes_by_station, const JointRefinementOptions& options) {
  std::vector<std::vector<ScanPlanes::KeyPoint>> key_points(planes_by_station.size());
  ParallelFor(planes_by_station.size(), options.num_threads, [&](size_t s) {
    if (planes_by_station[s] == nullptr) return;
    key_points[s] = planes_by_station[s]->SampleKeyPoints(
        options.key_point_spacing, options.max_key_points_per_scan, options.random_seed + s);
  });
  return key_points;
}

std::vector<LidarPlaneObservation> AssociateLidarObservations(
    const JointBundleProblem& problem, const std::vector<int>& stations,
    const std::vector<const ScanPlanes*>& planes_by_station,
    const std::vector<std::vector<ScanPlanes::KeyPoint>>& key_points,
    const JointRefinementOptions& options) {
  std::vector<std::vector<LidarPlaneObservation>> per_station(stations.size());
  ParallelFor(stations.size(), options.num_threads, [&](size_t k) {
    const int a = stations[k];
    if (planes_by_station[static_cast<size_t>(a)] == nullptr) return;
    const Rigid3d world_from_lidar_a = LidarFromWorld(problem, a).Inverse();
    const Eigen::Vector3d center_a = world_from_lidar_a.translation;
    // The nearest stations with a scan, within range.
    std::vector<std::pair<double, int>> near;
    for (int b : stations) {
      if (b == a || planes_by_station[static_cast<size_t>(b)] == nullptr) continue;
      const double d =
          (LidarFromWorld(problem, b).Inverse().translation - center_a).norm();
      if (d <= options.max_station_distance) near.emplace_back(d, b);
    }
    std::sort(near.begin(), near.end());
    if (near.size() > static_cast<size_t>(options.max_neighbour_stations)) {
      near.resize(static_cast<size_t>(options.max_neighbour_stations));
    }
    for (const auto& [distance, b] : near) {
      const Rigid3d b_from_a = LidarFromWorld(problem, b) * world_from_lidar_a;
      const ScanPlanes& planes_b = *planes_by_station[static_cast<size_t>(b)];
      for (const ScanPlanes::KeyPoint& key : key_points[static_cast<size_t>(a)]) {
        const auto patch = planes_b.NearestPlane(b_from_a * key.point,
                                                 options.max_association_distance);
        if (!patch) continue;
        per_station[k].push_back({a, key.point, b, patch->center, patch->normal});
      }
    }
  });
  std::vector<LidarPlaneObservation> observations;
  for (auto& list : per_station) {
    observations.insert(observations.end(), list.begin(), list.end());
  }
  return observations;
}

std::vector<JointPlaneObservation> AssociateJointObservations(
    const JointBundleProblem& problem, const std::vector<const ScanPlanes*>& planes_by_station,
    const JointRefinementOptions& options) {
  // The stations that see each point.
  std::vector<std::vector<int>> seen_by(problem.points_in_world.size());
  for (const BundleCameraObservation& o : problem.camera) {
    std::vector<int>& list = seen_by[o.point];
    if (std::find(list.begin(), list.end(), o.station) == list.end()) list.push_back(o.station);
  }
  std::vector<std::vector<JointPlaneObservation>> per_point(problem.points_in_world.size());
  const size_t max_stations = options.max_joint_stations_per_point > 0
                                  ? static_cast<size_t>(options.max_joint_stations_per_point)
                                  : std::numeric_limits<size_t>::max();
  ParallelFor(problem.points_in_world.size(), options.num_threads, [&](size_t p) {
    // The scanned stations that see the point, nearest scan first (ties by
    // station index, so the choice does not depend on the order of the
    // observations).
    struct InScan {
      double distance;
      int station;
      Eigen::Vector3d point_in_lidar;
    };
    std::vector<InScan> by_distance;
    for (int s : seen_by[p]) {
      if (planes_by_station[static_cast<size_t>(s)] == nullptr) continue;
      const Eigen::Vector3d in_lidar = LidarFromWorld(problem, s) * problem.points_in_world[p];
      by_distance.push_back({in_lidar.norm(), s, in_lidar});
    }
    std::sort(by_distance.begin(), by_distance.end(), [](const InScan& a, const InScan& b) {
      return a.distance != b.distance ? a.distance < b.distance : a.station < b.station;
    });
    for (const InScan& in_scan : by_distance) {
      if (per_point[p].size() >= max_stations) break;
      const int s = in_scan.station;
      const ScanPlanes& planes = *planes_by_station[static_cast<size_t>(s)];
      const auto patch = planes.NearestPlane(in_scan.point_in_lidar,
                                             options.max_association_distance);
      // Only planes as flat as the scan's own surfaces (a patch across a
      // step tilts towards it, and the texture sits at such steps).
      if (!patch || patch->rms > planes.plane_rms_limit()) continue;
      per_point[p].push_back({p, s, patch->center, patch->normal});
    }
  });
  std::vector<JointPlaneObservation> observations;
  for (auto& list : per_point) observations.insert(observations.end(), list.begin(), list.end());
  return observations;
}

namespace {

// Planes the caller keeps: nothing to build or free.
class KeptScanPlanes : public ScanPlanesSource {
 public:
  explicit KeptScanPlanes(const std::vector<const ScanPlanes*>& planes) : planes_(planes) {}
  std::vector<const ScanPlanes*> Acquire() override { return planes_; }
  void Release() override {}

 private:
  const std::vector<const ScanPlanes*>& planes_;
};

// Before a round's solve: which directions of the extrinsic its
// observations constrain (the others and the distrusted ones held), and,
// with `cross_check`, the directions the two kinds of LiDAR residual do not
// support: distrusted from then on, put back to the given value. True when
// the cross-check put a direction back.
bool HoldUnobservedExtrinsicDirections(const JointBundleOptions& bundle,
                                       const JointRefinementOptions& options, bool cross_check,
                                       std::vector<Vector6d>* distrusted,
                                       JointBundleProblem* problem, JointRefinementRound* r) {
  const Matrix6d prior_information = problem->extrinsic_prior->Information();
  const Rigid3d& given = problem->extrinsic_prior->lidar_from_rig;
  r->extrinsic = EstimateExtrinsicObservability(*problem, bundle);
  DecideObservedDirections(prior_information, options.min_extrinsic_information_ratio,
                           &r->extrinsic, *distrusted);
  const Vector6d offset = ExtrinsicOffset(problem->lidar_from_rig, given);
  r->extrinsic_halves = CompareExtrinsicHalves(r->extrinsic, offset);
  bool put_back = false;
  if (cross_check && options.extrinsic_cross_check_sigmas > 0) {
    Vector6d offset_whitened = r->extrinsic.whitening * offset;
    r->extrinsic_cross_check =
        CrossCheckExtrinsic(r->extrinsic, offset, options.extrinsic_cross_check_sigmas,
                            options.min_extrinsic_change_over_disagreement);
    for (const ExtrinsicCrossCheck& check : r->extrinsic_cross_check) {
      if (check.supported) continue;
      // The tested directions are orthonormal (whitened).
      const Vector6d& v = check.direction_whitened;
      offset_whitened -= v.dot(offset_whitened) * v;
      distrusted->push_back(v);
      put_back = true;
    }
    if (put_back) {
      problem->lidar_from_rig =
          ExtrinsicFromOffset(r->extrinsic.whitening.inverse() * offset_whitened, given);
      DecideObservedDirections(prior_information, options.min_extrinsic_information_ratio,
                               &r->extrinsic, *distrusted);
    }
  }
  problem->extrinsic_held_rows = r->extrinsic.held_rows;
  return put_back;
}

// After it, the pull test: each refined direction's change in the
// calibration's sigmas; those beyond max_extrinsic_change_sigmas become
// distrusted and the extrinsic goes back to the given one. True when it did.
bool PutBackPulledExtrinsic(const JointRefinementOptions& options,
                            std::vector<Vector6d>* distrusted, JointBundleProblem* problem,
                            JointRefinementRound* r) {
  const Rigid3d& given = problem->extrinsic_prior->lidar_from_rig;
  const Vector6d change = r->extrinsic.whitening * ExtrinsicOffset(problem->lidar_from_rig, given);
  for (const Vector6d& v : r->extrinsic.observed_whitened) {
    const double sigmas = std::abs(v.dot(change));
    if (sigmas <= options.max_extrinsic_change_sigmas) continue;
    distrusted->push_back(v);
    r->extrinsic_pulled.emplace_back((r->extrinsic.whitening.inverse() * v).normalized(), sigmas);
  }
  if (r->extrinsic_pulled.empty()) return false;
  problem->lidar_from_rig = given;
  return true;
}

// Keeps a stream's flags and precision through a scope, so that the rounds'
// fixed-point log lines leave the caller's formatting as it was.
class StreamFormatKept {
 public:
  explicit StreamFormatKept(std::ostream& stream)
      : stream_(stream), flags_(stream.flags()), precision_(stream.precision()) {}
  ~StreamFormatKept() {
    stream_.flags(flags_);
    stream_.precision(precision_);
  }
  StreamFormatKept(const StreamFormatKept&) = delete;
  StreamFormatKept& operator=(const StreamFormatKept&) = delete;

 private:
  std::ostream& stream_;
  std::ios::fmtflags flags_;
  std::streamsize precision_;
};

// The round's lines on the extrinsic: what was pulled, what is observed
// and held, the standard deviations.
void LogExtrinsic(const JointRefinementRound& r, std::ostream& log) {
  for (const ExtrinsicCrossCheck& check : r.extrinsic_cross_check) {
    if (check.supported) continue;
    log << std::setprecision(2) << "        lidar_from_rig: along "
        << DescribeExtrinsicDirection(check.direction) << " the residuals move it "
        << check.change << " sigmas of the calibration, the LiDAR-LiDAR ones alone "
        << check.with_lidar_only << ", the joint ones alone " << check.with_joint_only
        << " (sigmas " << check.sigma_lidar_only << " and " << check.sigma_joint_only
        << "): they disagree and one stands by the calibration; held at rig.json's value\n";
  }
  for (const ExtrinsicCrossCheck& check : r.extrinsic_holds_released) {
    if (check.supported) continue;
    log << std::setprecision(4) << "        lidar_from_rig: the hold along "
        << DescribeExtrinsicDirection(check.direction)
        << " cost the images (camera RMS " << r.camera_rms_before_holds << " -> "
        << r.camera_rms_under_holds << " px): released, the state before it back\n";
  }
  for (const auto& [direction, sigmas] : r.extrinsic_pulled) {
    log << std::setprecision(1) << "        lidar_from_rig: pulled " << sigmas
        << " sigmas of the calibration along " << DescribeExtrinsicDirection(direction)
        << ": the observations contradict rig.json there; held at its value, the round again\n";
  }
  log << std::setprecision(2) << "        lidar_from_rig: " << 6 - r.extrinsic.held.size()
      << " of 6 directions observed";
  for (const Vector6d& d : r.extrinsic.held) log << "; held " << DescribeExtrinsicDirection(d);
  if (!r.extrinsic_cross_check.empty()) {
    const ExtrinsicCrossCheck& last = r.extrinsic_cross_check.back();
    log << "; the LiDAR-LiDAR and joint residuals' largest disagreement left "
        << std::abs(last.with_lidar_only - last.with_joint_only) / last.sigma << " sigmas";
  }
  if (!r.extrinsic.reason.empty()) log << " (" << r.extrinsic.reason << ")";
  log << "; sigma rotation " << r.extrinsic.sigma[0] << " " << r.extrinsic.sigma[1] << " "
      << r.extrinsic.sigma[2] << " deg, translation " << 1000 * r.extrinsic.sigma[3] << " "
      << 1000 * r.extrinsic.sigma[4] << " " << 1000 * r.extrinsic.sigma[5] << " mm\n";
  const ExtrinsicHalvesComparison& h = r.extrinsic_halves;
  if (h.compared && h.change > 0) {
    log << "        lidar_from_rig: the two halves of the scans (stations before index "
        << h.split_station << ", and from it), each alone, along the change of " << h.change
        << " sigmas of the calibration all residuals make ("
        << DescribeExtrinsicDirection(h.direction) << "): " << h.first << " and " << h.second
        << " (sigmas " << h.sigma_first << " and "
        << h.sigma_second << "); their difference over the " << h.num_directions
        << " directions refined: chi-square " << h.chi_square << "\n";
  }
}

// The calibration test (JointRefinementOptions::min_extrinsic_fit_gain):
// the refined state solved again with the given extrinsic held; the
// refined extrinsic stays only where some kind of residual fits better.
void TestRefinedExtrinsicAgainstGiven(const JointBundleOptions& bundle,
                                      const JointRefinementOptions& options,
                                      JointBundleProblem* problem, JointRefinementResult* result,
                                      std::ostream* log) {
  const Rigid3d& given = problem->extrinsic_prior->lidar_from_rig;
  if (ExtrinsicOffset(problem->lidar_from_rig, given).norm() == 0) return;
  JointRefinementResult::ExtrinsicFitTest& test = result->extrinsic_fit;
  test.tested = true;
  test.refined = ComputeJointBundleStats(*problem);
  JointBundleProblem with_given = *problem;
  with_given.lidar_from_rig = given;
  with_given.extrinsic_held_rows = Eigen::MatrixXd(0, 6);
  JointBundleOptions held = bundle;
  held.refine_lidar_from_rig = false;
  const auto start = std::chrono::steady_clock::now();
  SolveJointBundle(&with_given, held);
  test.solve_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  test.given = ComputeJointBundleStats(with_given);
  test.gain = -1;
  const std::pair<const ResidualStats*, const ResidualStats*> kinds[] = {
      {&test.refined.camera, &test.given.camera},
      {&test.refined.lidar, &test.given.lidar},
      {&test.refined.joint, &test.given.joint}};
  for (const auto& [refined, with] : kinds) {
    if (refined->count == 0 || !(with->median > 0)) continue;
    test.gain = std::max(test.gain, 1 - refined->median / with->median);
  }
  test.refined_kept = test.gain >= options.min_extrinsic_fit_gain;
  if (log != nullptr) {
    const StreamFormatKept kept(*log);
    *log << std::fixed << std::setprecision(4)
         << "      lidar_from_rig: the refined extrinsic against rig.json's, held (median "
            "residuals "
         << test.refined.camera.median << " against " << test.given.camera.median << " px, "
         << test.refined.lidar.median << " against " << test.given.lidar.median << " m, "
         << test.refined.joint.median << " against " << test.given.joint.median
         << " m; best gain " << std::setprecision(1) << 100 * test.gain << "%; solve "
         << test.solve_seconds << " s): ";
    if (test.refined_kept) {
      *log << "the refined one fits better, kept\n" << std::flush;
    } else {
      *log << "it fits no better than by " << 100 * options.min_extrinsic_fit_gain
           << "%, rig.json's kept\n" << std::flush;
    }
  }
  if (!test.refined_kept) *problem = std::move(with_given);
}

}  // namespace

JointRefinementResult RefineJointly(JointBundleProblem* problem,
                                    const std::vector<int>& stations,
                                    const std::vector<const ScanPlanes*>& planes_by_station,
                                    const JointRefinementOptions& options, std::ostream* log) {
  KeptScanPlanes kept(planes_by_station);
  return RefineJointly(problem, stations, &kept, options, log);
}

JointRefinementResult RefineJointly(JointBundleProblem* problem,
                                    const std::vector<int>& stations, ScanPlanesSource* planes,
                                    const JointRefinementOptions& options, std::ostream* log) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  if (planes == nullptr) throw std::invalid_argument("joint refinement: no scan planes source");
  JointBundleOptions bundle = options.bundle;
  bundle.num_threads = options.num_threads;
  const Rigid3d right_from_left_given = problem->right_from_left;
  // The planes of this round (valid until released).
  auto acquire = [&]() {
    std::vector<const ScanPlanes*> planes_by_station = planes->Acquire();
    if (planes_by_station.size() != problem->rig_from_world.size()) {
      planes->Release();
      throw std::invalid_argument("joint refinement: one scan slot per station is needed");
    }
    return planes_by_station;
  };
  std::vector<std::vector<ScanPlanes::KeyPoint>> key_points;
  // Directions of the extrinsic (whitened) the observations pulled too far
  // or the two kinds of LiDAR residual did not support: held from then on.
  std::vector<Vector6d> distrusted;
  bool extrinsic_put_back = false;
  bool holds_released = false;
  JointRefinementResult result;
  double previous_cost = -1;
  using Clock = std::chrono::steady_clock;
  auto seconds_since = [](Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
  };
  int num_rounds = options.max_num_rounds;
  for (int round = 0; round < num_rounds; ++round) {
    const auto associate_start = Clock::now();
    {
      const std::vector<const ScanPlanes*> planes_by_station = acquire();
      // Sampled once: the key points stay the same through the rounds.
      if (round == 0) key_points = SampleScanKeyPoints(planes_by_station, options);
      problem->lidar = options.bundle.use_lidar
                           ? AssociateLidarObservations(*problem, stations, planes_by_station,
                                                        key_points, options)
                           : std::vector<LidarPlaneObservation>();
      problem->joint = options.bundle.use_joint
                           ? AssociateJointObservations(*problem, planes_by_station, options)
                           : std::vector<JointPlaneObservation>();
    }
    // The solve needs only the associations: the planes may go meanwhile.
    planes->Release();
    JointRefinementRound r;
    r.associate_seconds = seconds_since(associate_start);
    const auto solve_start = Clock::now();
    const bool with_prior = bundle.refine_lidar_from_rig && problem->extrinsic_prior.has_value();
    const bool may_cross_check = with_prior && round > 0 && !extrinsic_put_back && !holds_released;
    const size_t distrusted_before = distrusted.size();
    // The round's start, to come back to if its solve fits nothing better.
    std::optional<JointBundleProblem> round_start;
    if (options.max_solve_camera_median_increase > 0) round_start = *problem;
    const Rigid3d lidar_before = problem->lidar_from_rig;
    const bool cross_checked =
        with_prior && HoldUnobservedExtrinsicDirections(bundle, options, may_cross_check,
                                                        &distrusted, problem, &r);
    // The state before the cross-check's holds (they moved only the
    // extrinsic), to return to if the images pay for them.
    std::vector<Rigid3d> poses_before;
    std::vector<Eigen::Vector3d> points_before;
    Rigid3d right_before;
    if (cross_checked) {
      poses_before = problem->rig_from_world;
      points_before = problem->points_in_world;
      right_before = problem->right_from_left;
    }
    r.before = ComputeJointBundleStats(*problem);
    if (round == 0) result.initial = r.before;
    JointBundleSummary first;
    if (round == 0) {
      JointBundleOptions coarse = bundle;
      coarse.function_tolerance = std::max(bundle.function_tolerance,
                                           options.coarse_function_tolerance);
      first = SolveJointBundle(problem, coarse);
    }
    r.removed = RemoveJointBundleOutliers(problem, bundle);
    const JointBundleSummary summary = SolveJointBundle(problem, bundle);
    r.solve_seconds = seconds_since(solve_start);
    r.num_iterations = first.num_iterations + summary.num_iterations;
    r.after = ComputeJointBundleStats(*problem);
    r.num_camera = problem->camera.size();
    r.num_lidar = problem->lidar.size();
    r.num_joint = problem->joint.size();
    r.final_cost = summary.final_cost;
    r.right_rotation_refined = first.right_rotation_refined || summary.right_rotation_refined;
    if (round_start &&
        r.after.camera.median >
            (1 + options.max_solve_camera_median_increase) * r.before.camera.median &&
        !(r.after.lidar.median < r.before.lidar.median) &&
        !(r.after.joint.median < r.before.joint.median)) {
      *problem = std::move(*round_start);
      distrusted.resize(distrusted_before);
      result.undone_round = round + 1;
      result.undone_before = r.before;
      result.undone_after = r.after;
      if (log != nullptr) {
        const StreamFormatKept kept(*log);
        *log << std::fixed << std::setprecision(4) << "      round " << round + 1
             << ": the solve fitted nothing better (median residuals " << r.before.camera.median
             << " -> " << r.after.camera.median << " px, " << r.before.lidar.median << " -> "
             << r.after.lidar.median << " m, " << r.before.joint.median << " -> "
             << r.after.joint.median << " m): undone, the rounds end\n"
             << std::flush;
      }
      break;
    }
    if (cross_checked && options.max_hold_camera_rms_increase > 0 && !result.rounds.empty() &&
        r.after.camera.rms >
            (1 + options.max_hold_camera_rms_increase) * result.rounds.back().after.camera.rms) {
      r.camera_rms_before_holds = result.rounds.back().after.camera.rms;
      r.camera_rms_under_holds = r.after.camera.rms;
      distrusted.resize(distrusted_before);
      problem->rig_from_world = poses_before;
      problem->points_in_world = points_before;
      problem->lidar_from_rig = lidar_before;
      problem->right_from_left = right_before;
      problem->extrinsic_held_rows = Eigen::MatrixXd(0, 6);
      holds_released = true;
      r.extrinsic_holds_released = r.extrinsic_cross_check;
      r.extrinsic_cross_check.clear();
      r.after = ComputeJointBundleStats(*problem);
    }
    // The cross-check needs a solution to start from: not in the round
    // after the pull test put the extrinsic back.
    extrinsic_put_back = with_prior && PutBackPulledExtrinsic(options, &distrusted, problem, &r);
    // The poses settle with what the cross-check held in one more round.
    bool put_back = extrinsic_put_back || cross_checked;
    if (r.right_rotation_refined) {
      // Kept only while the turn is one the images resolve; judged after
      // every round, since a first round with a wrong extrinsic turns the
      // camera to make up for it and the later rounds take that back.
      r.right_turn_deg =
          RotationDistanceDeg(right_from_left_given.rotation, problem->right_from_left.rotation);
      double focal_px = 0;
      for (const BundleCameraObservation& o : problem->camera) focal_px = std::max(focal_px, o.focal_px);
      r.right_turn_px = r.right_turn_deg * M_PI / 180 * focal_px;
      if (r.right_turn_px < options.min_right_turn_px) {
        problem->right_from_left = right_from_left_given;
        bundle.refine_right_from_left_rotation = false;
        r.right_rotation_refined = false;
        put_back = true;
      }
    }
    r.extrinsic_step_m = (problem->lidar_from_rig.Inverse().translation -
                          lidar_before.Inverse().translation)
                             .norm();
    r.extrinsic_step_deg =
        RotationDistanceDeg(lidar_before.rotation, problem->lidar_from_rig.rotation);
    result.rounds.push_back(r);
    if (log != nullptr) {
      const StreamFormatKept kept(*log);
      *log << std::fixed << std::setprecision(4);
      *log << "      round " << round + 1 << ": " << r.num_camera << " camera, " << r.num_lidar
           << " LiDAR, " << r.num_joint << " joint observations; removed " << r.removed.camera
           << " / " << r.removed.lidar << " / " << r.removed.joint << "; RMS "
           << r.before.camera.rms << " -> " << r.after.camera.rms << " px, "
           << r.before.lidar.rms << " -> " << r.after.lidar.rms << " m, " << r.before.joint.rms
           << " -> " << r.after.joint.rms << " m" << std::setprecision(1) << " (associate "
           << r.associate_seconds << " s, solve " << r.solve_seconds << " s, "
           << r.num_iterations << " iterations)\n";
      if (bundle.refine_lidar_from_rig) {
        *log << std::setprecision(2) << "        lidar_from_rig moved " << 1000 * r.extrinsic_step_m
             << " mm, " << std::setprecision(4) << r.extrinsic_step_deg << " deg in the round\n";
      }
      if (with_prior) LogExtrinsic(r, *log);
      if (r.right_turn_deg > 0) {
        *log << std::setprecision(3) << "        the right camera turned by " << r.right_turn_deg
             << " deg (" << r.right_turn_px << " px at the image) against the LiDAR: ";
        if (r.right_rotation_refined) {
          *log << "refined\n";
        } else {
          *log << "below " << options.min_right_turn_px << " px, put back and held\n";
        }
      }
      *log << std::flush;
    }
    const bool extrinsic_settled =
        !bundle.refine_lidar_from_rig || (r.extrinsic_step_m <= options.min_extrinsic_step_m &&
                                          r.extrinsic_step_deg <= options.min_extrinsic_step_deg);
    const bool settled = previous_cost >= 0 && extrinsic_settled &&
                         std::abs(summary.final_cost - previous_cost) <=
                             options.min_relative_cost_change * previous_cost;
    previous_cost = summary.final_cost;
    // A camera or an extrinsic put back needs one more round to settle the
    // poses with it (a bounded number: what is put back is held from then
    // on).
    if (put_back) {
      if (round + 1 == num_rounds) ++num_rounds;
      previous_cost = -1;
      continue;
    }
    if (settled) {
      result.rounds_settled = true;
      break;
    }
  }
  if (!result.rounds_settled && result.undone_round == 0 && !result.rounds.empty() &&
      log != nullptr) {
    const JointRefinementRound& last = result.rounds.back();
    const StreamFormatKept kept(*log);
    *log << "      the rounds reached their limit (" << result.rounds.size()
         << ", --BundleAdjustment.max_num_rounds) before they settled";
    if (bundle.refine_lidar_from_rig) {
      *log << std::fixed << std::setprecision(2) << ": the last one moved lidar_from_rig "
           << 1000 * last.extrinsic_step_m << " mm, " << std::setprecision(4)
           << last.extrinsic_step_deg << " deg";
    }
    *log << "\n" << std::flush;
  }
  if (bundle.refine_lidar_from_rig && problem->extrinsic_prior.has_value() &&
      options.min_extrinsic_fit_gain > 0) {
    TestRefinedExtrinsicAgainstGiven(bundle, options, problem, &result, log);
  }
  const JointRefinementResult::ExtrinsicFitTest& fit = result.extrinsic_fit;
  if (fit.tested && fit.refined_kept && !distrusted.empty() &&
      options.min_extrinsic_fit_gain_to_release_holds > 0 &&
      fit.gain >= options.min_extrinsic_fit_gain_to_release_holds) {
    if (log != nullptr) {
      const StreamFormatKept kept(*log);
      *log << std::fixed << std::setprecision(1)
           << "      lidar_from_rig: rig.json's value is wrong (with the refined one a kind's "
              "median is "
           << 100 * fit.gain << "% lower), so the " << distrusted.size()
           << " direction(s) held at it are released: the rounds again, without the pull test "
              "and the cross-check\n"
           << std::flush;
    }
    JointRefinementOptions released = options;
    released.extrinsic_cross_check_sigmas = 0;
    released.max_extrinsic_change_sigmas = std::numeric_limits<double>::infinity();
    released.min_extrinsic_fit_gain = 0;  // rig.json's value has lost already
    released.min_extrinsic_fit_gain_to_release_holds = 0;
    problem->extrinsic_held_rows = Eigen::MatrixXd(0, 6);
    JointRefinementResult again = RefineJointly(problem, stations, planes, released, log);
    const int first_rounds = static_cast<int>(result.rounds.size());
    result.holds_released_after_test = static_cast<int>(distrusted.size());
    result.rounds.insert(result.rounds.end(), again.rounds.begin(), again.rounds.end());
    // An undone solve of either run is reported (the second's wins: it is
    // the last word on the state).
    if (again.undone_round > 0) {
      result.undone_round = first_rounds + again.undone_round;
      result.undone_before = again.undone_before;
      result.undone_after = again.undone_after;
    }
    result.rounds_settled = again.rounds_settled;
    result.final = again.final;
    return result;
  }
  // The calibration test has the final state's residuals already.
  result.final = !fit.tested           ? ComputeJointBundleStats(*problem)
                 : fit.refined_kept ? fit.refined
                                    : fit.given;
  return result;
}

}  // namespace colmap_lidar
