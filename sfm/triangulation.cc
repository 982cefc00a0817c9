#include "sfm/triangulation.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <set>
#include <stdexcept>
#include <unordered_map>

#include <Eigen/Dense>

#include "base/rays.h"
#include "base/union_find.h"

namespace colmap_lidar {

std::vector<std::vector<TrackElement>> BuildTracks(const std::vector<TwoViewGeometryRow>& rows,
                                                     const std::vector<uint32_t>& use_image,
                                                     size_t min_length) {
  const std::set<uint32_t> allowed(use_image.begin(), use_image.end());
  // Each keypoint a node, numbered as first seen.
  std::unordered_map<uint64_t, size_t> node_of;
  std::vector<uint64_t> keys;
  UnionFind sets;
  auto node = [&](uint32_t image_id, uint32_t point2D_idx) {
    const uint64_t key = (static_cast<uint64_t>(image_id) << 32) | point2D_idx;
    const auto [it, inserted] = node_of.emplace(key, keys.size());
    if (inserted) {
      keys.push_back(key);
      sets.Add();
    }
    return it->second;
  };
  for (const TwoViewGeometryRow& row : rows) {
    if (row.geometry.config == static_cast<int>(TwoViewGeometryConfig::kDegenerate)) continue;
    if (!allowed.empty() && (allowed.count(row.image_id1) == 0 || allowed.count(row.image_id2) == 0)) {
      continue;
    }
    for (const FeatureMatch& m : row.geometry.inlier_matches) {
      const size_t a = node(row.image_id1, m.point2D_idx1);  // numbered in this order
      const size_t b = node(row.image_id2, m.point2D_idx2);
      sets.Union(a, b);
    }
  }
  std::map<size_t, std::vector<TrackElement>> by_root;
  for (size_t n = 0; n < keys.size(); ++n) {
    by_root[sets.Find(n)].push_back({static_cast<uint32_t>(keys[n] >> 32),
                                static_cast<uint32_t>(keys[n] & 0xffffffffu)});
  }
  std::vector<std::vector<TrackElement>> tracks;
  for (auto& [root, track] : by_root) {
    if (track.size() < min_length) continue;
    std::sort(track.begin(), track.end(), [](const TrackElement& a, const TrackElement& b) {
      return a.image_id != b.image_id ? a.image_id < b.image_id : a.point2D_idx < b.point2D_idx;
    });
    tracks.push_back(std::move(track));
  }
  std::sort(tracks.begin(), tracks.end(), [](const auto& a, const auto& b) {
    return a.front().image_id != b.front().image_id ? a.front().image_id < b.front().image_id
                                                    : a.front().point2D_idx < b.front().point2D_idx;
  });
  return tracks;
}

bool TriangulationOptions::Check(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!(max_reprojection_error_px > 0)) return fail("triangulation max_reprojection_error_px must be positive");
  if (min_num_views < 2) return fail("triangulation min_num_views must be at least 2");
  if (!(min_triangulation_angle_deg >= 0 && min_triangulation_angle_deg < 90)) {
    return fail("triangulation min_triangulation_angle_deg must be in [0, 90)");
  }
  if (max_num_samples < 1) return fail("triangulation max_num_samples must be at least 1");
  return true;
}

namespace {

uint64_t SplitMix(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

struct Evaluation {
  std::vector<size_t> inliers;  // best observation per view
  double error_sum = 0;
};

// Observations within the threshold, in front of their camera, one per view
// (the one with the smallest error).
Evaluation Evaluate(const Eigen::Vector3d& point, const std::vector<TriangulationView>& views,
                    const std::vector<TrackObservation>& track,
                    const std::vector<Eigen::Vector2d>& normalised,
                    const std::vector<double>& focal, double threshold_px) {
  std::map<size_t, std::pair<double, size_t>> best_per_view;
  for (size_t k = 0; k < track.size(); ++k) {
    const Eigen::Vector3d p = views[track[k].view].cam_from_world * point;
    if (p.z() <= 1e-9) continue;
    const double error = focal[k] * (p.head<2>() / p.z() - normalised[k]).norm();
    if (!(error <= threshold_px)) continue;
    auto [it, inserted] = best_per_view.emplace(track[k].view, std::make_pair(error, k));
    if (!inserted && error < it->second.first) it->second = {error, k};
  }
  Evaluation e;
  for (const auto& [view, best] : best_per_view) {
    e.inliers.push_back(best.second);
    e.error_sum += best.first;
  }
  std::sort(e.inliers.begin(), e.inliers.end());
  return e;
}

// Gauss-Newton on the pixel reprojection errors of the inliers.
Eigen::Vector3d Refine(Eigen::Vector3d point, const std::vector<TriangulationView>& views,
                       const std::vector<TrackObservation>& track,
                       const std::vector<Eigen::Vector2d>& normalised,
                       const std::vector<double>& focal, const std::vector<size_t>& inliers) {
  for (int iteration = 0; iteration < 10; ++iteration) {
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    for (size_t k : inliers) {
      const Rigid3d& T = views[track[k].view].cam_from_world;
      const Eigen::Vector3d p = T * point;
      if (p.z() <= 1e-9) return point;
      Eigen::Matrix<double, 2, 3> d_proj;
      d_proj << 1 / p.z(), 0, -p.x() / (p.z() * p.z()), 0, 1 / p.z(), -p.y() / (p.z() * p.z());
      const Eigen::Matrix<double, 2, 3> J = focal[k] * d_proj * T.rotation.toRotationMatrix();
      const Eigen::Vector2d r = focal[k] * (p.head<2>() / p.z() - normalised[k]);
      H += J.transpose() * J;
      g += J.transpose() * r;
    }
    const Eigen::Vector3d step = H.ldlt().solve(-g);
    if (!step.allFinite()) return point;
    point += step;
    if (step.norm() < 1e-10 * (1 + point.norm())) break;
  }
  return point;
}

}  // namespace

std::optional<TriangulatedTrack> TriangulateTrack(const std::vector<TriangulationView>& views,
                                                  const std::vector<TrackObservation>& track,
                                                  const TriangulationOptions& options,
                                                  uint64_t track_seed) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  std::vector<Eigen::Vector2d> normalised(track.size());
  std::vector<double> focal(track.size());
  std::vector<Eigen::Vector3d> ray_in_world(track.size());
  for (size_t k = 0; k < track.size(); ++k) {
    if (track[k].view >= views.size()) throw std::invalid_argument("track observation of an unknown view");
    const TriangulationView& view = views[track[k].view];
    normalised[k] = view.camera->CamFromImg(track[k].pixel);
    focal[k] = view.camera->MeanFocalLength();
    ray_in_world[k] = (view.cam_from_world.rotation.conjugate() *
                       normalised[k].homogeneous()).normalized();
  }
  // The candidate samples: pairs of observations of different views.
  std::vector<std::pair<size_t, size_t>> pairs;
  for (size_t a = 0; a < track.size(); ++a) {
    for (size_t b = a + 1; b < track.size(); ++b) {
      if (track[a].view != track[b].view) pairs.push_back({a, b});
    }
  }
  if (pairs.empty()) return std::nullopt;
  uint64_t state = options.random_seed * 0x9E3779B97F4A7C15ull ^ track_seed;
  if (pairs.size() > static_cast<size_t>(options.max_num_samples)) {
    for (size_t k = 0; k < static_cast<size_t>(options.max_num_samples); ++k) {
      const size_t pick = k + SplitMix(state) % (pairs.size() - k);
      std::swap(pairs[k], pairs[pick]);
    }
    pairs.resize(static_cast<size_t>(options.max_num_samples));
  }
  const double min_angle_cos = std::cos(options.min_triangulation_angle_deg * M_PI / 180);
  std::optional<Evaluation> best;
  Eigen::Vector3d best_point = Eigen::Vector3d::Zero();
  for (const auto& [a, b] : pairs) {
    if (ray_in_world[a].dot(ray_in_world[b]) > min_angle_cos) continue;
    const std::optional<Eigen::Vector3d> hypothesis =
        TriangulateRays({RayOf(views[track[a].view].cam_from_world,
                               normalised[a].homogeneous().normalized()),
                         RayOf(views[track[b].view].cam_from_world,
                               normalised[b].homogeneous().normalized())},
                        0.0);
    if (!hypothesis) continue;
    const Eigen::Vector3d& point = *hypothesis;
    Evaluation e = Evaluate(point, views, track, normalised, focal,
                            options.max_reprojection_error_px);
    if (!best || e.inliers.size() > best->inliers.size() ||
        (e.inliers.size() == best->inliers.size() && e.error_sum < best->error_sum)) {
      best = std::move(e);
      best_point = point;
    }
  }
  if (!best || best->inliers.size() < static_cast<size_t>(options.min_num_views)) {
    return std::nullopt;
  }
  TriangulatedTrack result;
  result.point_in_world = Refine(best_point, views, track, normalised, focal, best->inliers);
  Evaluation refined = Evaluate(result.point_in_world, views, track, normalised, focal,
                                options.max_reprojection_error_px);
  if (refined.inliers.size() < static_cast<size_t>(options.min_num_views)) return std::nullopt;
  // The sample's rays met at min_triangulation_angle_deg or more, but the
  // refinement over all inliers can move the point far along rays that are
  // nearly parallel (a distant point ahead of a driving car), as far as
  // infinity, where every ray reprojects within the threshold: the
  // inliers' rays must meet at the minimum angle at the refined point too.
  std::vector<Eigen::Vector3d> centers;
  for (size_t k : refined.inliers) {
    centers.push_back(views[track[k].view].cam_from_world.Inverse().translation);
  }
  if (LargestAngleAtPointDeg(result.point_in_world, centers) <
      options.min_triangulation_angle_deg) {
    return std::nullopt;
  }
  result.inliers = std::move(refined.inliers);
  result.mean_error_px = refined.error_sum / static_cast<double>(result.inliers.size());
  return result;
}

}  // namespace colmap_lidar
