// RANSAC triangulation of feature tracks (paper, "RANSAC Triangulation"):
// tracks are chained from COLMAP's verified inlier matches over all images;
// per track two views are sampled, the point is triangulated from their rays
// (base/rays.h), the views that see it within the reprojection threshold are
// counted, and the largest such set (at least min_num_views views) is kept
// and refined; the refined point's inlier rays must still meet at
// min_triangulation_angle_deg (refinement can push a point with nearly
// parallel rays towards infinity).
//
// Views are images with known cam_from_world and intrinsics. Errors are in
// pixels: observations are undistorted once into normalised coordinates and
// the normalised residual is scaled by the camera's mean focal length.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "colmap_ext/camera_models.h"
#include "colmap_ext/database.h"
#include "base/rigid3.h"
#include "colmap_ext/sparse_model.h"

namespace colmap_lidar {

// Connected components of the keypoints under the inlier matches of `rows`
// (rows whose config is DEGENERATE or that have no inliers add nothing),
// with at least `min_length` elements; each track sorted by (image, point),
// tracks in order of their smallest element. Only images in
// `use_image` (if not empty) take part.
std::vector<std::vector<TrackElement>> BuildTracks(const std::vector<TwoViewGeometryRow>& rows,
                                                     const std::vector<uint32_t>& use_image,
                                                     size_t min_length);

struct TriangulationOptions {
  double max_reprojection_error_px = 4.0;
  int min_num_views = 3;                    // images, at least 2
  double min_triangulation_angle_deg = 1.0;  // between the rays of the sample and the inliers'
  int max_num_samples = 50;                 // view pairs tried per track (all if fewer)
  uint64_t random_seed = 1;
  bool Check(std::string* error) const;
};

// A view: the image's camera and pose.
struct TriangulationView {
  const Camera* camera = nullptr;
  Rigid3d cam_from_world;
};

struct TriangulatedTrack {
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();
  std::vector<size_t> inliers;  // indices into the track's observations, one per image
  double mean_error_px = 0;
};

// One observation of a track: its view and its keypoint in pixels.
struct TrackObservation {
  size_t view = 0;  // index into the views
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

// RANSAC over pairs of observations of different images; nullopt when no
// sample gives min_num_views inlier images in front of their cameras.
// Deterministic for a given options.random_seed and `track_seed`.
std::optional<TriangulatedTrack> TriangulateTrack(const std::vector<TriangulationView>& views,
                                                  const std::vector<TrackObservation>& track,
                                                  const TriangulationOptions& options,
                                                  uint64_t track_seed);

}  // namespace colmap_lidar
