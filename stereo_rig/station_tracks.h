// Feature tracks between two stations, the input of their relative motion
// (the paper's 3-view and 4-view cases).
//
// The four views of a station pair (a, b) are 0 = i (left of a), 1 = j (right
// of a), 2 = k (left of b), 3 = l (right of b). COLMAP's verified matches
// among them (six image pairs: the stereo pair of each station and the four
// cross pairs) are joined into tracks by union-find over (view, point2D_idx).
// Only tracks seen in 3 or 4 views are kept: each of them has a view in both
// stations. Two-view tracks are counted and dropped (the paper does not use
// them for motion), as are tracks that join two different keypoints of one
// image (inconsistent).
//
// A two-view geometry takes part if its config is neither UNDEFINED (0) nor
// DEGENERATE (1) and it has inlier matches.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "colmap_ext/database.h"
#include "stereo_rig/relative_motion.h"
#include "stereo_rig/stations.h"

namespace colmap_lidar {

enum StationView : int { kViewI = 0, kViewJ = 1, kViewK = 2, kViewL = 3 };
constexpr int kNumStationViews = 4;

// The kinds of kept tracks, by the views that see them: the values of
// ViewType (relative_motion.h).
constexpr int kNumTrackTypes = 5;

struct StationTrack {
  // The keypoint of each view (indexed by StationView); nullopt where the view
  // does not see the track.
  std::array<std::optional<uint32_t>, kNumStationViews> point2D_idx;

  int num_views() const;
  // Only for a track of 3 or 4 views.
  ViewType type() const;
};

struct StationPairTracks {
  // Tracks of 3 or 4 views, sorted by point2D_idx (view i first, a view that
  // does not see the track before one that does).
  std::vector<StationTrack> tracks;
  // Number of kept tracks of each type, indexed by ViewType.
  std::array<int, kNumTrackTypes> count_by_type{};
  // Dropped: tracks joining two keypoints of one image.
  int num_inconsistent = 0;
  // Dropped: tracks of 2 views (a stereo pair's included).
  int num_two_view = 0;
};

// The geometry of the pair of images (id1, id2), with inlier columns in that
// order, or nullopt if the pair has none.
using TwoViewGeometryLookup =
    std::function<std::optional<TwoViewGeometry>(uint32_t image_id1, uint32_t image_id2)>;

// Tracks among the images `image_ids` (indexed by StationView; nullopt for a
// view the station lacks). Throws std::invalid_argument if one image id is
// given for two views.
StationPairTracks BuildStationPairTracks(
    const std::array<std::optional<uint32_t>, kNumStationViews>& image_ids,
    const TwoViewGeometryLookup& geometry_of_pair);

// The same, reading the geometries of the images of stations a and b from
// `db`.
StationPairTracks BuildStationPairTracks(const Database& db, const Station& a, const Station& b);

// True if the geometry takes part in tracks and motion: config neither
// UNDEFINED nor DEGENERATE, and inlier matches present.
bool IsUsableTwoViewGeometry(const TwoViewGeometry& geometry);

struct StationPairCandidate {
  int station_a = 0;  // indices into StationSet::stations, station_a < station_b
  int station_b = 0;
  // Inlier matches of the usable geometries of the cross image pairs (an image
  // of a with an image of b), summed.
  int num_inlier_matches = 0;
};

// Station pairs whose usable cross image pairs hold `min_matches` inlier
// matches or more in all, sorted by (station_a, station_b); a pair without
// any usable cross geometry is never a candidate. Reads every two-view
// geometry of `db` once.
std::vector<StationPairCandidate> CandidateStationPairs(const Database& db,
                                                        const StationSet& stations,
                                                        int min_matches);
// The same from rows already read (Database::ReadAllTwoViewGeometries).
std::vector<StationPairCandidate> CandidateStationPairs(
    const std::vector<TwoViewGeometryRow>& rows, const StationSet& stations, int min_matches);

}  // namespace colmap_lidar
