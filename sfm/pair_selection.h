// Pair selection from the scans (issue 13): the image pairs worth matching,
// chosen before COLMAP's matching, so that a survey of hundreds of stations
// need not match every pair.
//
//   1. The scans are chained in station-name order: each is registered onto
//      the previous placed one with GICP (lidar/scan_registration.h), from
//      the previous step's motion; a scan that does not
//      register (or cannot be read) leaves its station unplaced, and the
//      chain goes on from the next one in a new frame.
//   2. Each camera's view of the surface: its own station's scan points that
//      project into its image within max_view_depth_m, as voxels in the
//      chain's frame.
//   3. Two stations of one frame are a pair when a camera of one sees at
//      least min_overlap of the other's voxels on its own scan's surface,
//      at a similar distance and with a similar stretch of the surface
//      (features could match; from the voxel's normal), the
//      views widened by margin_deg and by drift_fraction of the path between
//      them for the chain's drift.
//   4. A station that is unplaced, or the first or last of its frame, is
//      paired with its fallback_neighbours nearest stations in name order
//      as well (said in the log), and the ends of a frame with each other
//      as if it were a ring (a survey that returns to its start closes its
//      loop there, where the chain has drifted most).
// The image pairs: both images of a station with each other, and the four
// image pairs of every selected station pair.
#pragma once

#include <iosfwd>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "base/rigid3.h"
#include "lidar/scan_registration.h"
#include "stereo_rig/relative_motion.h"
#include "stereo_rig/stations.h"

namespace colmap_lidar {

struct PairSelectionOptions {
  ScanRegistrationOptions registration;  // the chain's (coarse, then fine GICP)
  double max_view_depth_m = 30;   // a camera sees its scan's surface up to this depth
  double voxel_size = 0.5;        // the views' voxels, m
  double min_overlap = 0.02;      // share of a view's voxels the other camera sees
  double margin_deg = 5;          // each view widened by this, degrees
  double drift_fraction = 0.02;   // and by this share of the chain's path between them
  // A voxel counts where features could match: the two cameras see it from
  // distances at most max_scale_ratio apart and, where the scan gives the
  // voxel's surface a normal, with a transition tilt of at most
  // max_transition_tilt (the stretch of one view's image of the surface
  // against the other's; 2 is about what SIFT bears: a frontal view against
  // one 60 degrees off, or two views 50 degrees off the normal on either
  // side, whose rays are 100 degrees apart, at 1); where it has none, from
  // directions at most max_view_angle_deg apart (as the generator's
  // ground-truth overlap counts everywhere).
  double max_transition_tilt = 2;
  double max_view_angle_deg = 60;
  double max_scale_ratio = 2;
  int fallback_neighbours = 2;    // name-order neighbours of an unplaced station, each side
  // The match list pairs left with left and right with right of two
  // stations; with this, also left with right both ways (twice the matching).
  // The stereo matches within each station link the four images of a
  // station pair into the same tracks either way: on the 60-station loop the
  // cross pairs gave 8% more triangulated points and 7 more of 200 valid
  // motions, and changed the model's rigid ATE by 0.2 mm (docs/BENCHMARKS.md).
  bool cross_side_pairs = false;
  int num_threads = -1;           // -1 = all cores
  bool Check(std::string* error) const;
};

struct PairSelection {
  // By station index: the station's rig in its frame's world, nullopt when
  // unplaced; the frame (chain segment) it belongs to, -1 when unplaced.
  std::vector<std::optional<Rigid3d>> rig_from_world;
  std::vector<int> frame;
  // Selected station pairs (i < j), sorted; each also says why.
  std::vector<std::pair<int, int>> station_pairs;
  size_t num_by_overlap = 0, num_by_fallback = 0;
  std::vector<std::string> warnings;  // one line per unplaced station or broken chain
};

// The transition tilt between two views of a surface patch (Morel and Yu's
// ASIFT): how much one view's image of the patch is stretched against the
// other's. Each view compresses the patch by its tilt t = 1 / cos(theta)
// (theta its angle from the normal) along the patch's direction towards the
// camera; for tilts t, s along directions phi apart the transition tilt tau
// solves tau + 1 / tau = (t / s + s / t) cos^2 phi + (t s + 1 / (t s))
// sin^2 phi. Two views from either side of the normal at the same angle see
// the same image (tau = 1) although their rays are far apart; SIFT matches
// up to tau of about 2. Infinite when a view grazes the patch or the two
// rays meet it from opposite sides.
// ray_a, ray_b: from each camera to the patch (any length); normal: unit.
double TransitionTilt(const Eigen::Vector3d& ray_a, const Eigen::Vector3d& ray_b,
                      const Eigen::Vector3d& normal);

// Selects the station pairs of `stations` (scans from Station::lidar_path)
// with the rig's cameras and lidar_from_rig. Progress to `log` if not null.
PairSelection SelectStationPairs(const StationSet& stations, const StereoRig& stereo,
                                 const Rigid3d& lidar_from_rig, const PairSelectionOptions& options,
                                 std::ostream* log);

// COLMAP's match list for `matches_importer --match_type pairs`: one
// "NAME1 NAME2" line per image pair, names as in the database (`image_names`
// by image id), through the atomic writer: each station's left and right
// image, then per selected station pair left-left and right-right, and with
// `cross_side_pairs` left-right and right-left too. Returns the number of
// lines.
// Before the work: a file at `path` that is not a match list (a line that is
// not two names and one space) is refused, not replaced (CheckReplaceable).
void CheckMatchListReplaceable(const std::string& path);
size_t WriteImagePairs(const std::string& path, const StationSet& stations,
                       const std::map<uint32_t, std::string>& image_names,
                       const PairSelection& selection, bool cross_side_pairs);

}  // namespace colmap_lidar
