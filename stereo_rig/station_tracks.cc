#include "stereo_rig/station_tracks.h"

#include <algorithm>
#include <map>
#include <stdexcept>
#include <unordered_map>
#include <utility>

#include "base/union_find.h"

namespace colmap_lidar {
namespace {

// The six image pairs among the four views: the two stereo pairs, then the
// four cross pairs.
constexpr std::pair<StationView, StationView> kViewPairs[] = {
    {kViewI, kViewJ}, {kViewK, kViewL}, {kViewI, kViewK},
    {kViewI, kViewL}, {kViewJ, kViewK}, {kViewJ, kViewL},
};

// Union-find over the keypoints (view, point2D_idx) that the matches touch:
// each keypoint a node, numbered as first seen.
class KeypointUnionFind {
 public:
  int Node(int view, uint32_t point2D_idx) {
    const uint64_t key = (static_cast<uint64_t>(view) << 32) | point2D_idx;
    const auto [it, inserted] = node_of_key_.emplace(key, static_cast<int>(sets_.size()));
    if (inserted) {
      sets_.Add();
      keypoints_.emplace_back(view, point2D_idx);
    }
    return it->second;
  }

  int Find(int node) { return static_cast<int>(sets_.Find(static_cast<size_t>(node))); }
  void Union(int a, int b) { sets_.Union(static_cast<size_t>(a), static_cast<size_t>(b)); }

  int num_nodes() const { return static_cast<int>(sets_.size()); }
  const std::pair<int, uint32_t>& keypoint(int node) const { return keypoints_[node]; }

 private:
  std::unordered_map<uint64_t, int> node_of_key_;
  UnionFind sets_;
  std::vector<std::pair<int, uint32_t>> keypoints_;  // (view, point2D_idx) of each node
};

}  // namespace

int StationTrack::num_views() const {
  return static_cast<int>(std::count_if(point2D_idx.begin(), point2D_idx.end(),
                                        [](const auto& idx) { return idx.has_value(); }));
}

ViewType StationTrack::type() const {
  const int views = num_views();
  if (views == 4) return ViewType::kFourView;
  if (views != 3) {
    throw std::logic_error("a track of " + std::to_string(views) + " views has no type");
  }
  // Named by the view it lacks.
  if (!point2D_idx[kViewL]) return ViewType::kIJK;
  if (!point2D_idx[kViewK]) return ViewType::kIJL;
  if (!point2D_idx[kViewJ]) return ViewType::kIKL;
  return ViewType::kJKL;
}

bool IsUsableTwoViewGeometry(const TwoViewGeometry& geometry) {
  return geometry.config != static_cast<int>(TwoViewGeometryConfig::kUndefined) &&
         geometry.config != static_cast<int>(TwoViewGeometryConfig::kDegenerate) &&
         !geometry.inlier_matches.empty();
}

StationPairTracks BuildStationPairTracks(
    const std::array<std::optional<uint32_t>, kNumStationViews>& image_ids,
    const TwoViewGeometryLookup& geometry_of_pair) {
  for (int v = 0; v < kNumStationViews; ++v) {
    for (int w = v + 1; w < kNumStationViews; ++w) {
      if (image_ids[v] && image_ids[v] == image_ids[w]) {
        throw std::invalid_argument("image " + std::to_string(*image_ids[v]) +
                                    " is given for two views of a station pair");
      }
    }
  }

  KeypointUnionFind keypoints;
  for (const auto& [v, w] : kViewPairs) {
    if (!image_ids[v] || !image_ids[w]) continue;
    const std::optional<TwoViewGeometry> geometry = geometry_of_pair(*image_ids[v], *image_ids[w]);
    if (!geometry || !IsUsableTwoViewGeometry(*geometry)) continue;
    for (const FeatureMatch& match : geometry->inlier_matches) {
      keypoints.Union(keypoints.Node(v, match.point2D_idx1), keypoints.Node(w, match.point2D_idx2));
    }
  }

  // Gather each component's keypoints per view. Nodes are distinct
  // keypoints, so a second node in one view makes the component inconsistent.
  struct Component {
    StationTrack track;
    bool inconsistent = false;
  };
  std::map<int, Component> components;  // by root node
  for (int node = 0; node < keypoints.num_nodes(); ++node) {
    Component& component = components[keypoints.Find(node)];
    const auto& [view, point2D_idx] = keypoints.keypoint(node);
    std::optional<uint32_t>& slot = component.track.point2D_idx[view];
    if (slot) component.inconsistent = true;
    slot = point2D_idx;
  }

  StationPairTracks result;
  for (const auto& [root, component] : components) {
    if (component.inconsistent) {
      ++result.num_inconsistent;
    } else if (component.track.num_views() == 2) {
      ++result.num_two_view;
    } else {
      ++result.count_by_type[static_cast<int>(component.track.type())];
      result.tracks.push_back(component.track);
    }
  }
  std::sort(
      result.tracks.begin(), result.tracks.end(),
      [](const StationTrack& x, const StationTrack& y) { return x.point2D_idx < y.point2D_idx; });
  return result;
}

StationPairTracks BuildStationPairTracks(const Database& db, const Station& a, const Station& b) {
  return BuildStationPairTracks(
      {a.left_image_id, a.right_image_id, b.left_image_id, b.right_image_id},
      [&db](uint32_t image_id1, uint32_t image_id2) {
        return db.ReadTwoViewGeometry(image_id1, image_id2);
      });
}

std::vector<StationPairCandidate> CandidateStationPairs(const Database& db,
                                                        const StationSet& stations,
                                                        int min_matches) {
  return CandidateStationPairs(db.ReadAllTwoViewGeometries(), stations, min_matches);
}

std::vector<StationPairCandidate> CandidateStationPairs(
    const std::vector<TwoViewGeometryRow>& rows, const StationSet& stations, int min_matches) {
  std::map<std::pair<int, int>, int> inliers_of_pair;
  for (const TwoViewGeometryRow& row : rows) {
    if (!IsUsableTwoViewGeometry(row.geometry)) continue;
    const auto first = stations.station_of_image.find(row.image_id1);
    const auto second = stations.station_of_image.find(row.image_id2);
    if (first == stations.station_of_image.end() || second == stations.station_of_image.end()) {
      continue;
    }
    const int s1 = first->second.station_index, s2 = second->second.station_index;
    if (s1 == s2) continue;  // a stereo pair
    inliers_of_pair[std::minmax(s1, s2)] += static_cast<int>(row.geometry.inlier_matches.size());
  }
  std::vector<StationPairCandidate> candidates;
  for (const auto& [pair, num_inliers] : inliers_of_pair) {
    if (num_inliers >= min_matches) candidates.push_back({pair.first, pair.second, num_inliers});
  }
  return candidates;
}

}  // namespace colmap_lidar
