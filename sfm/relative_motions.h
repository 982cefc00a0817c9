// The relative-motion table: the metric motion of every candidate pair of
// stations (paper, "Relative Motion Estimation"), solved in parallel from
// COLMAP's verified two-view geometries.
//
// For each candidate pair (enough verified inlier matches between the images
// of the two stations), the feature tracks among their four images are built
// (station_tracks.h), turned into pixel correspondences with the database's
// keypoints, and solved with the view type that has the most
// correspondences (relative_motion.h). Stations are ordered by name; a pair
// (i, j) has i before j and its motion is left_j_from_left_i.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "colmap_ext/database.h"
#include "stereo_rig/relative_motion.h"
#include "colmap_ext/rig_config.h"
#include "stereo_rig/stations.h"

namespace colmap_lidar {

struct RelativeMotionsOptions {
  RelativeMotionOptions motion;
  // Candidate pairs: verified inlier matches summed over the four image
  // pairs between the two stations, count. >= 1.
  int min_num_matches = 30;
  // Use 4-view correspondences only (the standard stereo treatment), for
  // comparison with the paper's relaxation to 3-view ones.
  bool four_view_only = false;
  int num_threads = -1;  // worker threads; -1 = all cores
  bool Check(std::string* error) const;
};

struct StationPairMotion {
  int station_i = -1;  // index into StationSet::stations
  int station_j = -1;
  RelativeMotion motion;
};

struct RelativeMotionsResult {
  int num_candidates = 0;
  std::vector<StationPairMotion> solved;  // in candidate order
  std::vector<StationPairMotion> failed;  // with motion.failure_reason
};

// The stereo rig of the stations: the intrinsics of rig.json where it gives
// them, else those of the database camera of the stations' images; the
// right camera's cam_from_rig. Throws std::runtime_error naming what is
// missing.
StereoRig StereoRigFromConfig(const RigConfig& rig, const Database& db,
                              const StationSet& stations);

// Solves every candidate pair. Progress and each failure (with its reason)
// go to `log`.
RelativeMotionsResult SolveRelativeMotions(const Database& db, const StationSet& stations,
                                           const StereoRig& rig,
                                           const RelativeMotionsOptions& options,
                                           std::ostream* log);

// The CSV contract, header exactly
// station_i,station_j,view_type,num_correspondences,num_inliers,qw,qx,qy,qz,tx,ty,tz
// (solved pairs only; the pose is left_j_from_left_i). Written through a
// temporary file renamed into place.
void WriteRelativeMotionsCsv(const std::string& path, const StationSet& stations,
                             const std::vector<StationPairMotion>& motions);

// Before the work: a file at `path` that is not a relative-motion table (its
// first line not that header) is refused, not replaced (CheckReplaceable).
void CheckRelativeMotionsCsvReplaceable(const std::string& path);

// One row of that CSV, as read back.
struct RelativeMotionRecord {
  std::string station_i;  // station names
  std::string station_j;
  std::string view_type;  // ViewTypeName()
  int num_correspondences = 0;
  int num_inliers = 0;
  Rigid3d left_j_from_left_i;
};

// Reads a relative-motion table written by WriteRelativeMotionsCsv. Throws
// std::runtime_error naming the file (and the line) for a missing file, a
// different header, a row without 12 fields, a malformed or non-finite
// number, a quaternion far from unit length (|q| outside [0.99, 1.01]; it is
// normalised otherwise), a station paired with itself or a pair listed twice.
std::vector<RelativeMotionRecord> ReadRelativeMotionsCsv(const std::string& path);

}  // namespace colmap_lidar
