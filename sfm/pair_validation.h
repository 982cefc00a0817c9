// Validation of the relative motions between stations (paper, "Relative
// Motion Validation"): the occupancy-grid consistency check (GC) with the
// stations' LiDAR scans, then the triplet cycle check with a success rate
// per edge (sfm/cycle_check.h), and the rejections written into
// COLMAP's two_view_geometries.
//
// Frames. A motion is left_j_from_left_i (the rig frame is the left camera's);
// each scan's grid is built in its own LiDAR frame with the sensor at the
// origin. With L = lidar_from_rig (rig.json) the grid check maps the occupied
// cells of scan i into scan j with
//   lidar_j_from_lidar_i = L * left_j_from_left_i * L^-1
// and those of scan j into scan i with its inverse. A pair passes the grid
// check when both consistency ratios exceed min_consistency_ratio.
//
// This library joins the LiDAR core (`lidar`, no COLMAP formats) with the
// stations and the database (`stereo_rig`, `colmap_ext`).
#pragma once

#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

#include "colmap_ext/database.h"
#include "base/rigid3.h"
#include "sfm/image_consistency.h"
#include "lidar/occupancy_grid.h"
#include "sfm/cycle_check.h"
#include "sfm/lidar_backbone.h"
#include "stereo_rig/stations.h"

namespace colmap_lidar {

struct PairValidationOptions {
  // The LiDAR backbone (sfm/lidar_backbone.h): each motion tested against
  // what the scans' own registrations predict; where that prediction decides
  // (it contradicts the motion, or confirms it in every direction), the other
  // checks do not judge the motion. Needs the scans and lidar_from_rig.
  // Off here, on in the mapper (ForTheMapper): filter_pairs reads motions
  // without covariances and refuses it (docs/VALIDATION.md).
  bool backbone_check = false;
  LidarBackboneOptions backbone;
  bool grid_check = true;
  ScanGridOptions grid;
  // r_c threshold: a pair passes if r_c(i -> j) and r_c(j -> i) both exceed it.
  double min_consistency_ratio = 0.6;
  // Image evidence through LiDAR depth (sfm/image_consistency.h): run
  // where the validation is given the stations' images (a database).
  bool image_check = true;
  ImageConsistencyOptions image;
  // Off for a check on its own (filter_pairs, Table I); the pipeline's
  // validation is ForTheMapper(). Runs on the pairs that passed the grid
  // and image checks (all pairs without them).
  bool cycle_check = false;
  CycleCheckOptions cycle;
  int num_threads = -1;  // -1 = all cores
  bool Check(std::string* error) const;
  // The mapper's validation: the defaults with the triplet cycle check and
  // the LiDAR backbone on (the backbone needs the motions' covariances,
  // which only the mapper solves).
  static PairValidationOptions ForTheMapper() {
    PairValidationOptions options;
    options.cycle_check = true;
    options.backbone_check = true;
    return options;
  }
};

// The occupancy grids of the stations' scans, by station index; null where a
// station has no scan or its scan cannot be used (then `warnings` says why,
// naming the file).
struct StationGrids {
  std::vector<std::unique_ptr<ScanOccupancyGrid>> grids;
  std::vector<std::string> warnings;
  size_t NumUsable() const;
};

// Reads every scan (lidar/scan_io.h) and builds its grid, in parallel.
// Unreadable, truncated, malformed, empty or all-NaN scans leave their
// station without a grid and with a warning; nothing throws for them.
// Progress goes to `log` when it is not null.
StationGrids BuildStationGrids(const std::vector<std::string>& scan_paths,
                               const ScanGridOptions& options, int num_threads,
                               std::ostream* log);

// The grids of the scans of `stations` (Station::lidar_path; none for a
// station without scan), with the warnings of BuildStationGrids.
StationGrids BuildStationGrids(const StationSet& stations, const ScanGridOptions& options,
                               int num_threads, std::ostream* log);

// The outcome for one motion. A check that was not run (or could not be run:
// a scan is missing) rejects nothing: its `*_valid` is true.
struct PairValidation {
  int station_i = -1;
  int station_j = -1;
  bool grid_checked = false;  // both scans usable and grid_check on
  ConsistencyRatio rc_ij;     // cells of scan i in the grid of scan j
  ConsistencyRatio rc_ji;
  bool grid_valid = true;
  ImageConsistency image;      // image.checked: both stations usable and image_check on
  bool image_valid = true;
  BackboneTest backbone;       // backbone.tested: a prediction and the motion's covariance
  std::vector<int> backbone_path;  // the prediction's stations, i to j
  bool cycle_checked = false;  // cycle_check on and the pair took part
  EdgeCycleResult cycle;       // success rate r_s over the triplets
  bool cycle_valid = true;
  // backbone.confirms where the backbone decides, else grid_valid &&
  // image_valid && cycle_valid.
  bool valid = true;
  // Why the pair was rejected: "backbone", "grid", "image", "cycle" (the
  // check that decided, the first that failed), empty when valid.
  std::string RejectedBy() const;
  // Which evidence decided the verdict: "backbone" where it decides, else
  // the check that rejected, else the last that judged and passed
  // ("cycle", "image", "grid"), "none" when no check judged the pair.
  std::string DecidedBy() const;
};

// The grid check of one motion, both ways (equation (1)).
void CheckGridConsistency(const ScanOccupancyGrid& grid_i, const ScanOccupancyGrid& grid_j,
                          const Rigid3d& left_j_from_left_i, const Rigid3d& lidar_from_rig,
                          double min_consistency_ratio, PairValidation* result);

// Validates `motions` (station indices into `grids.grids`), results in the
// same order. Throws std::invalid_argument for bad options or station indices
// outside the grids.
// With `images` (not null, options.image_check on) the image check runs on
// every motion as well; the cycle check then takes the motions that passed
// both the grid and the image check. With `backbone` (not null,
// options.backbone_check on) every motion with a covariance is tested
// against it first; a motion it decides enters the cycle check by that
// verdict and keeps it. The backbone is completed on the way: the pairs of
// undecided motions that its chain could not guess within reach are
// registered from the image-sharpened chain's guess and join it
// (RegisterPairsBeyondReach), so a second validation reuses them.
std::vector<PairValidation> ValidateStationPairs(const std::vector<MotionEdge>& motions,
                                                 const StationGrids& grids,
                                                 const Rigid3d& lidar_from_rig,
                                                 const PairValidationOptions& options,
                                                 std::ostream* log,
                                                 const StationImageEvidence* images = nullptr,
                                                 LidarBackbone* backbone = nullptr);

// The LiDAR backbone of `stations`' scans with direct registrations of the
// motions' station pairs (BuildLidarBackbone); unreadable scans leave their
// station out of it. Progress and warnings to `log`.
LidarBackbone BuildStationBackbone(const StationSet& stations,
                                   const std::vector<MotionEdge>& motions,
                                   const LidarBackboneOptions& options, std::ostream* log);

// The whole validation of `motions` between `stations`: the LiDAR backbone
// when options.backbone_check, the grids of their scans when options.grid_check (each unusable scan's warning written to
// `log` as "warning: ..."), then ValidateStationPairs. Progress to `log`.
// With `database` and `rig` (both not null) and options.image_check, the
// image evidence of the stations is read as well and the image check runs.
struct StationPairsValidation {
  LidarBackbone backbone;  // no stations without the backbone check
  StationGrids grids;  // empty grids without the grid check
  StationImageEvidence images;  // no stations without the image check
  std::vector<PairValidation> validations;
};
StationPairsValidation ValidateStationPairsWithScans(const StationSet& stations,
                                                     const std::vector<MotionEdge>& motions,
                                                     const Rigid3d& lidar_from_rig,
                                                     const PairValidationOptions& options,
                                                     std::ostream* log,
                                                     const Database* database = nullptr,
                                                     const StereoRig* rig = nullptr);

// A finished model against its own scans: every pair of the model's
// stations with usable grids whose sensors are at most max_distance_m apart
// (0: the grids' range) is grid-checked at the model's poses
// (rig_from_world by station index). The pairs returned fail: one scan's
// surfaces lie in the other's seen-through space (r_c at most
// min_consistency_ratio one way) although the model puts them together.
// Only pairs whose rigs turn by at most max_rotation_deg from each other
// are checked (farther apart, occlusions and grazing views make correct
// poses disagree too). `num_checked` (not null) receives the number of
// pairs checked.
std::vector<PairValidation> FindModelScanContradictions(
    const std::vector<int>& model_stations, const std::vector<Rigid3d>& rig_from_world,
    const StationGrids& grids, const Rigid3d& lidar_from_rig, double max_distance_m,
    double min_consistency_ratio, int num_threads, size_t* num_checked = nullptr,
    double max_rotation_deg = 180);

// A finished model against its own images: the image check
// (CheckImageConsistency) at the model's poses, on the same station pairs
// as FindModelScanContradictions (sensors at most max_distance_m apart, 0:
// no bound; rigs turned by at most max_rotation_deg) whose stations take
// part in `evidence`. The pairs returned fail it for "conflicts" or
// "only_repeated" (their `image` set): "unconfirmed" alone is no
// contradiction, little overlap or a wide baseline confirms little at true
// poses too. In the model's pair order. `num_checked` (not null) receives
// the number of pairs the check judged (ImageConsistency::checked).
std::vector<PairValidation> FindModelImageContradictions(
    const std::vector<int>& model_stations, const std::vector<Rigid3d>& rig_from_world,
    const StationImageEvidence& evidence, const ImageConsistencyOptions& options,
    double max_distance_m, double max_rotation_deg, int num_threads,
    size_t* num_checked = nullptr);

struct RejectionSummary {
  size_t station_pairs_rejected = 0;
  size_t station_pairs_unvalidated = 0;   // marked because they had no motion (option)
  size_t image_pairs_marked = 0;          // rows set to DEGENERATE without inliers
  size_t image_pairs_already_marked = 0;  // rows to mark that were so already
};

// Marks every two_view_geometries row between an image of station i and an
// image of station j of each invalid pair as DEGENERATE with no inlier
// matches (COLMAP 3.8's mapper builds its correspondence graph from the inlier
// matches, so such a pair adds nothing), saving the original rows first
// (Database::UpdateTwoViewGeometries; restore_two_view_geometries undoes it).
// With `reject_unvalidated`, rows between two different stations that no
// validation covers (their motion failed or was never tried) are marked too:
// only validated station pairs reach COLMAP then. Rows within one station and
// rows of images outside the stations are never changed. One transaction.
RejectionSummary MarkRejectedPairsDegenerate(Database* database, const StationSet& stations,
                                             const std::vector<PairValidation>& validations,
                                             bool reject_unvalidated = false);

// The CSV contract, header exactly
//   station_i,station_j,rc_ij,rc_ji,grid_valid,success_rate,cycle_valid,valid,
//   image_distinct_rate,image_conflict_rate,image_valid,rejected_by,
//   decided_by,backbone_mahalanobis_sq,backbone_unconstrained
// (the first eight as before, the image check's numbers and the reason
// after them, then the evidence that decided and the backbone's test), one
// row per validation in order, station names, the ratios, r_s and the
// squared Mahalanobis distance with 6 decimals ("nan" where not computed),
// flags 0/1, rejected_by one of backbone, grid, image, cycle or empty,
// decided_by one of backbone, grid, image, cycle, none, and the backbone's
// unconstrained directions in words (no commas; empty when none). Written
// through a temporary file renamed into place.
inline constexpr const char* kPairValidationCsvHeader =
    "station_i,station_j,rc_ij,rc_ji,grid_valid,success_rate,cycle_valid,valid,"
    "image_distinct_rate,image_conflict_rate,image_valid,rejected_by,"
    "decided_by,backbone_mahalanobis_sq,backbone_unconstrained";
// Before the work: a file at `path` that is not a validation table (its
// first line not that header) is refused, not replaced (CheckReplaceable).
void CheckPairValidationCsvReplaceable(const std::string& path);
void WritePairValidationCsv(const std::string& path, const StationSet& stations,
                            const std::vector<PairValidation>& validations);

}  // namespace colmap_lidar
