// The outer loop of the joint pose refinement (paper, "Joint Pose
// Refinement"): each round associates observations with the scans' local
// planes at the current poses, then solves the joint bundle adjustment
// (sfm/joint_bundle_adjustment.h), removes the outliers beyond the
// thresholds and solves again; rounds end when the cost changes little.
//   - LiDAR observations: key points sampled from each scan, mapped into the
//     scans of the nearest stations within range, each against the plane
//     of the nearest patch there (lidar/scan_planes.h);
//   - joint observations: each visual point against the nearest patch of the
//     scan of every station whose cameras see it.
// Camera observations are given and only ever removed (outliers).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "lidar/scan_planes.h"
#include "sfm/joint_bundle_adjustment.h"

namespace colmap_lidar {

struct JointRefinementOptions {
  JointBundleOptions bundle;
  double key_point_spacing = 0.5;       // m, one key point per voxel of this side
  // 400: on the 60-station loop 800 gave twice the LiDAR observations (and
  // 8% more of the mapper's peak memory) for the same poses and extrinsic
  // (rigid ATE 2.8 against 2.1 mm, extrinsic within 7 mm / 0.03 degree both).
  size_t max_key_points_per_scan = 400;
  // LiDAR observations join a scan to its max_neighbour_stations nearest
  // stations closer than max_station_distance (at the current poses).
  double max_station_distance = 10;     // m
  int max_neighbour_stations = 4;
  // A mapped key point or visual point takes the patch around its nearest
  // scan point only when that point is this close.
  double max_association_distance = 0.2;  // m
  // A visual point takes joint observations in the scans of at most this
  // many of the stations that see it, the nearest to it first (where the
  // scan is densest and its range error smallest); 0: all of them. The
  // point's other stations are tied to it by their camera observations.
  int max_joint_stations_per_point = 2;
  // Rounds, at most: each associates at the state the last one left, so
  // the extrinsic comes to its fixed point step by step (each round's
  // association follows the state a little), and where the observations
  // constrain a direction weakly (the height of the LiDAR along a straight
  // corridor, seen only through the cameras' few degrees of pitch) it takes
  // many rounds. The README demo's corridor from 5 cm / 2 degrees off
  // moved 58, 33, 14, 5.9, 3.8, 2.6, 1.4, 0.6 mm in its first eight rounds
  // (0.9 cm from the truth after 4, 0.3 mm after 14).
  int max_num_rounds = 16;
  // The right camera's rotation (bundle.refine_right_from_left_rotation) is
  // refined, and after each round kept only while it has turned by at least
  // this much at the image (angle times focal length, pixels); otherwise it
  // is put back as given, held from then on, and one more round settles
  // the poses. A smaller turn is within what the other residuals' small
  // systematic errors make of a free rotation (0.10-0.21 px on generated
  // corridors with a true rig, which doubled the error of the poses);
  // KITTI's calibration needs 0.5 px.
  double min_right_turn_px = 0.3;
  // lidar_from_rig is refined only in the directions the observations
  // constrain (with bundle.refine_lidar_from_rig and a problem's
  // extrinsic_prior): each round estimates the extrinsic's marginal
  // information from its associations (EstimateExtrinsicObservability) and
  // holds at the given value every direction whose information is below
  // this multiple of the prior's (DecideObservedDirections): 4, where the
  // data alone know a direction at least twice as well (in standard
  // deviation) as the prior.
  double min_extrinsic_information_ratio = 4;
  // A direction the observations pull the extrinsic along by more than
  // this many of the calibration's sigmas (in the prior's whitened
  // coordinates) is held at the given value from then on, and the round is
  // done again from the given extrinsic: the data contradict a calibration
  // that claims to be that good (KITTI's scans, not corrected for the car's
  // motion during a sweep, pull the extrinsic 40 cm forward), and a good
  // calibration is not made worse. A user whose calibration is rougher
  // says so in rig.json (lidar_from_rig_sigma).
  double max_extrinsic_change_sigmas = 3;
  // From the second round on (the state then a solution; not in the round
  // after the pull test put the extrinsic back), where both kinds of LiDAR
  // residual take part: a refined direction along which the LiDAR-LiDAR
  // and the joint residuals, each alone with the camera's, disagree by more
  // than this many sigmas, while one of them finds the calibration within
  // this many of its own sigmas (or the calibration lies between them), is
  // held at the given value from then on (CrossCheckExtrinsic): a
  // systematic error of one kind (KITTI's beam elevations) tilts the
  // extrinsic; a wrong calibration moves both kinds to the same side (from
  // a 2 degree error they agree to a few tenths of the prior's sigma). 0:
  // no cross-check. Nothing is held when the change is at least
  // min_extrinsic_change_over_disagreement times the largest such
  // disagreement: a calibration that far off is corrected.
  double extrinsic_cross_check_sigmas = 3;
  double min_extrinsic_change_over_disagreement = 3;
  // A round whose cross-check held directions is undone when its solve
  // leaves the camera residuals' RMS more than this fraction above the
  // round before: the images, which no LiDAR error touches, pay for the
  // holds, so the kind the calibration stood by was the one in error. The
  // holds are released, the state before them comes back, and no
  // cross-check runs again. KITTI 02's holds (the beams' pitch) cost the
  // images 1.2%; on a generated loop with every key point of its scans
  // (seed 14, from 5 cm / 2 degrees off, max_key_points_per_scan 2000)
  // wrong holds cost them 10% and left the extrinsic 4.3 cm / 0.33 degree
  // off. 0: holds are never released.
  double max_hold_camera_rms_increase = 0.05;
  // A round whose solve leaves the camera residuals' median more than this
  // fraction above where the round's solve started, while neither kind of
  // LiDAR residual's median comes out any lower, fitted nothing better (the
  // medians, not the RMS: a solve that fits most observations better and
  // leaves a few outliers far off raises the RMS): its state
  // (poses, points, extrinsic, observations) is undone and the rounds end.
  // On the generated sparse loop of seed 5 from 5 cm / 2 degrees off (with
  // planes at max_plane_rms_quantile 0.95), a
  // two-station first model's second round ended at a median of 1.55 px
  // from 0.50 px (LiDAR 4.6 -> 16 mm, joint 2.2 -> 57 mm) with the extrinsic
  // pulled 7 sigmas away, and the model's extrinsic 8 cm / 1.8 degrees off.
  // 0: never.
  double max_solve_camera_median_increase = 0.05;
  // After the rounds, when the extrinsic moved from the given value: the
  // calibration test. The state is solved once more with lidar_from_rig
  // held at the given value (the same observations, from the refined
  // state), and the refined extrinsic is kept only when it fits the
  // observations better: the median of at least one kind of residual
  // (camera, LiDAR-LiDAR, joint) lower by at least this fraction than with
  // the given one. Otherwise the given calibration explains the data as
  // well, the move is what the observations' systematic errors (or noise)
  // make of a free extrinsic, and the solve with the given value is kept.
  // KITTI 02 with its own calibration: 0.3-5.5% over 8 RANSAC seeds (the
  // rounds, at most 4 then, had moved it 1.9-5.5 cm; 0.6-6.2% with the
  // rounds until the extrinsic settles); the same with rig.json 5.8 cm / 2
  // degrees off: 71-76%; generated corridors 5 cm / 2 degrees off: 76-88%,
  // 1 cm / 0.25 degree off: 29%, true: 0.1%. 0: no test.
  double min_extrinsic_fit_gain = 0.1;
  // When the calibration test finds the refined extrinsic fitting far
  // better (a gain of at least this) while the pull test or the
  // cross-check held directions at the given value, the given value is
  // wrong and so are those holds, which judged the data against it: the
  // holds are released and the rounds run again from the refined state
  // without the pull test and the cross-check (the unobserved directions
  // are still held). A generated corridor of seed 7 from 5 cm / 2 degrees
  // off: the cross-check held three directions at rig.json's value in its
  // second round, the calibration test's gain was 85%, and the extrinsic
  // ended 4.0 cm / 0.29 degree off; with the holds released, 0.9 mm /
  // 0.04 degree. Where rig.json is right the gain is a few percent (KITTI
  // 02: 0.3-6%). 0: never.
  double min_extrinsic_fit_gain_to_release_holds = 0.5;
  // Rounds stop when |cost - previous cost| <= this * previous cost and,
  // with the extrinsic refined, the round moved it by at most
  // min_extrinsic_step_m (the LiDAR's origin in the rig) and
  // min_extrinsic_step_deg: with steps shrinking by about a factor 0.6 a
  // round, what is left to go is about 1.5 times the last step.
  double min_relative_cost_change = 1e-3;
  double min_extrinsic_step_m = 0.5e-3;
  double min_extrinsic_step_deg = 0.005;
  // The first round starts from the pose graph: a coarse solve (stopping at
  // this function tolerance) brings the outliers out, they go, and the full
  // solve follows. Later rounds start converged: their new associations are
  // judged at once, and one full solve follows.
  double coarse_function_tolerance = 1e-5;
  uint64_t random_seed = 1;
  int num_threads = 1;  // -1 = all cores
  bool Check(std::string* error) const;
};

struct JointRefinementRound {
  size_t num_camera = 0, num_lidar = 0, num_joint = 0;  // observations associated / kept
  OutlierCounts removed;
  JointBundleStats before, after;
  double final_cost = 0;
  double associate_seconds = 0, solve_seconds = 0;
  int num_iterations = 0;  // of both solves
  // Whether the right camera's rotation was refined in (and kept after)
  // the round, and how far from the given one it had turned after it
  // (degrees, and pixels at the image; 0 when held).
  bool right_rotation_refined = false;
  double right_turn_deg = 0, right_turn_px = 0;
  // The extrinsic's observability in the round (estimated = false when the
  // extrinsic was not refined with a prior).
  ExtrinsicObservability extrinsic;
  // Directions found pulled beyond max_extrinsic_change_sigmas after this
  // round's solve (direction in e, the pull in sigmas); the round's result
  // was then put back to the given extrinsic.
  std::vector<std::pair<Vector6d, double>> extrinsic_pulled;
  // The cross-check of the two kinds before the round's solve (the
  // directions tested); the unsupported ones were put back to the given
  // value and held.
  std::vector<ExtrinsicCrossCheck> extrinsic_cross_check;
  // What the two halves of the scans each make of the extrinsic at the
  // round's start (CompareExtrinsicHalves, on the directions refined before
  // the cross-check): whether the change is one the data make everywhere.
  ExtrinsicHalvesComparison extrinsic_halves;
  // The cross-check's tests whose holds this round undid
  // (max_hold_camera_rms_increase), and the camera residuals' RMS of the
  // round before and under the holds.
  std::vector<ExtrinsicCrossCheck> extrinsic_holds_released;
  double camera_rms_before_holds = 0, camera_rms_under_holds = 0;
  // How far the round moved lidar_from_rig (from its start to its end,
  // after any put-back): the LiDAR's origin in the rig frame, metres, and
  // the rotation, degrees.
  double extrinsic_step_m = 0, extrinsic_step_deg = 0;
};

struct JointRefinementResult {
  JointBundleStats initial, final;
  std::vector<JointRefinementRound> rounds;
  // The round (1-based) whose solve max_solve_camera_median_increase undid (it
  // is not in `rounds`), 0 when none; its stats before and after the solve.
  int undone_round = 0;
  JointBundleStats undone_before, undone_after;
  // The directions the pull test and the cross-check held at the given
  // value that min_extrinsic_fit_gain_to_release_holds released (0: none;
  // the rounds that followed are in `rounds` after the first ones).
  int holds_released_after_test = 0;
  // Whether the rounds ended settled (min_relative_cost_change and the
  // extrinsic's steps); false when they reached max_num_rounds first or a
  // solve was undone.
  bool rounds_settled = false;
  // The calibration test (min_extrinsic_fit_gain): whether it ran, the
  // residuals with the refined extrinsic and with the given one held (the
  // same observations), the largest relative fall of a kind's median from
  // the given to the refined, whether the refined one was kept, and the
  // time of the solve with the given one.
  struct ExtrinsicFitTest {
    bool tested = false;
    JointBundleStats refined, given;
    double gain = 0;
    bool refined_kept = true;
    double solve_seconds = 0;  // the solve with the given extrinsic
  } extrinsic_fit;
};

// The key points of every scan (empty for stations without planes), sampled
// once: they stay the same through the rounds.
std::vector<std::vector<ScanPlanes::KeyPoint>> SampleScanKeyPoints(
    const std::vector<const ScanPlanes*>& planes_by_station, const JointRefinementOptions& options);

// Where the rounds find the scans' planes. Each round asks for them
// (Acquire) to sample key points (the first round) and associate, and lets
// them go (Release) before it solves, so that a source may free them while
// the adjustment needs the memory and build them again for the next round.
// Acquire must give the same planes each time (the same scans, the same
// options): the rounds then do not depend on whether they were kept.
class ScanPlanesSource {
 public:
  virtual ~ScanPlanesSource() = default;
  // One slot per station of the problem: station s's planes, nullptr where
  // it has none. Valid until the next Release.
  virtual std::vector<const ScanPlanes*> Acquire() = 0;
  virtual void Release() = 0;
};

// Refines `problem` in place: its poses, points and lidar_from_rig, and its
// camera observations (outliers removed); its LiDAR and joint observations
// are replaced by each round's associations and are those of the last round
// on return. The source's slot s is station s's scan; problem->rig_from_world
// holds every station, only those in `stations` take part. Progress, one line
// per round, goes to `log` if not null (a round's association time includes
// the planes' Acquire).
JointRefinementResult RefineJointly(JointBundleProblem* problem,
                                    const std::vector<int>& stations, ScanPlanesSource* planes,
                                    const JointRefinementOptions& options, std::ostream* log);
// The same with planes that stay in memory throughout (planes_by_station[s]:
// station s's scan, nullptr: none).
JointRefinementResult RefineJointly(JointBundleProblem* problem,
                                    const std::vector<int>& stations,
                                    const std::vector<const ScanPlanes*>& planes_by_station,
                                    const JointRefinementOptions& options, std::ostream* log);

// The associations of one round at the problem's current state (exposed for
// tests): LiDAR observations (planes within max_plane_rms) and joint
// observations (planes also within the scan's own plane_rms_limit()).
std::vector<LidarPlaneObservation> AssociateLidarObservations(
    const JointBundleProblem& problem, const std::vector<int>& stations,
    const std::vector<const ScanPlanes*>& planes_by_station,
    const std::vector<std::vector<ScanPlanes::KeyPoint>>& key_points,
    const JointRefinementOptions& options);
std::vector<JointPlaneObservation> AssociateJointObservations(
    const JointBundleProblem& problem, const std::vector<const ScanPlanes*>& planes_by_station,
    const JointRefinementOptions& options);

}  // namespace colmap_lidar
