// Local plane patches of a LiDAR scan for the point-to-plane residuals of the
// joint bundle adjustment (paper, "Joint Pose Refinement": e = n^T (x - y)
// against a local patch (y, n)). Everything is in the scan's own frame (sensor
// at the origin), metres. A patch is the PCA plane of the k scan points nearest
// a query, kept if small (k-th neighbour within a radius) and flat (RMS below a
// bound). FLANN's single KD-tree finds the neighbours, behind a private
// struct; the indexed points are kept once, in float (12 bytes a point, plus
// FLANN's 12 and its nodes).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace colmap_lidar {

struct PlanePatch {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // centroid of the patch's points
  // Unit; oriented towards the sensor (normal.dot(-center) >= 0), so that the
  // signed distance normal.dot(x - center) is positive in front of the surface.
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double rms = 0;  // RMS point-to-plane distance of the patch's points, m
  int num_points = 0;
};

struct ScanPlanesOptions {
  // Points of a patch (the k nearest of the query). 20: with 10, the range
  // noise (1.5 cm in the generated scans) tilts the normals by degrees and
  // biases the extrinsic by centimetres along a corridor.
  int num_neighbours = 20;
  double max_patch_radius = 0.5;  // m: the k-th neighbour farther than this -> no patch
  double max_plane_rms = 0.03;    // m: a flatter fit is needed
  // Each scan's own flatness limit (plane_rms_limit()), below max_plane_rms
  // where the scan is finer than that; the joint residuals take only planes
  // within it (sfm/joint_refinement.h), NearestPlane and the key points
  // max_plane_rms alone. When a scan is indexed, patches are fitted at up to
  // kPlaneRmsSamples of its indexed points, spread evenly through the index,
  // and the limit is this quantile of their rms, clamped to
  // [min_plane_rms_limit, max_plane_rms] (max_plane_rms wins where the two
  // cross). Most patches lie on one surface and their rms is the scan's
  // range noise; a patch that straddles a step (a sign a few centimetres off
  // its wall, a box on a floor) is rougher, and its plane is tilted towards
  // the step, where the images' texture is: such joint residuals biased the
  // extrinsic by a centimetre vertically on the generated 30-station sparse
  // and corridor scenes (9.4 and 6.6 mm; 1.4 and 0.8 mm with the limit;
  // docs/BENCHMARKS.md, issue 16, fifth part). The LiDAR-LiDAR residuals
  // keep such patches: corners and steps are what they see along a wall, and
  // without them a generated 10-station loop bent by 2 cm. KITTI's scans are
  // rougher (their 95% quantile is 8-9 cm): max_plane_rms decides there.
  // 1 = max_plane_rms alone.
  double max_plane_rms_quantile = 0.95;
  double min_plane_rms_limit = 0.005;  // m: the limit is never below this
  // The patch's spread across (square root of the middle eigenvalue of its
  // covariance) must be at least this fraction of its spread along (the
  // largest): points from one or two rings of a spinning LiDAR lie near a
  // line, and the normal of such a patch is poorly defined. 0 rejects only
  // exactly collinear points.
  double min_spread_ratio = 0.2;
  double min_range = 0.3;         // m: closer scan points are ignored (the robot itself)
  double max_range = 30;          // m: farther points are ignored
  // m: the indexed points are thinned to one per voxel of this side (the
  // point nearest the voxel's centroid), which bounds a scan's memory where
  // the scanner sampled the surface more densely than the patches need;
  // 0 indexes every point.
  double index_voxel_size = 0;
  // Positive finite values, num_neighbours >= 3, min_range < max_range,
  // 0 < max_plane_rms_quantile <= 1, 0 <= index_voxel_size < max_patch_radius.
  // The message names the option.
  bool Check(std::string* error) const;
};

// The plane patches of one scan. Immutable once built: copies share the index,
// and every method may be called from several threads at once.
class ScanPlanes {
 public:
  // Builds the index over the finite points within [min_range, max_range]
  // (range = distance from the sensor). Throws std::invalid_argument for bad
  // options.
  ScanPlanes(const std::vector<Eigen::Vector3d>& points_in_scan, const ScanPlanesOptions& options);

  // Points in the index.
  size_t NumPoints() const;
  const ScanPlanesOptions& options() const { return options_; }
  // The scan's own flatness limit (ScanPlanesOptions::
  // max_plane_rms_quantile), m; NearestPlane does not apply it.
  double plane_rms_limit() const { return plane_rms_limit_; }
  // Patches fitted to find plane_rms_limit.
  static constexpr size_t kPlaneRmsSamples = 2000;

  // The plane of the num_neighbours indexed points nearest to `query` (scan
  // frame), fitted by PCA: center = their centroid, normal = the eigenvector of
  // the smallest eigenvalue of their covariance. When the index holds fewer
  // than num_neighbours points, all of them make the patch. nullopt when the
  // index is empty or `query` is not finite, the nearest point is farther than
  // max_distance from `query`, the farthest of the neighbours is farther than
  // max_patch_radius from `query`, fewer than 3 points or points on one line
  // (no plane through them is defined), or the fit's rms exceeds
  // max_plane_rms.
  //
  // Thread-safe: const and without shared mutable state. The KD-tree search
  // (FLANN's exact single-index k-NN, one core) only reads the tree; its
  // scratch space is local to the call.
  std::optional<PlanePatch> NearestPlane(const Eigen::Vector3d& query, double max_distance) const;

  // Key points for LiDAR-LiDAR residuals. The indexed points are thinned to at
  // most one per voxel of side `spacing` (cell floor(p / spacing)): the point
  // nearest the centroid of the voxel's points (the lowest index among equally
  // near ones), so that the key point is a measured point near the middle of
  // what the voxel saw. A key point is kept only if its own
  // NearestPlane(point, spacing) exists. If more than max_count would remain,
  // a uniformly random max_count of them are kept, drawn by a seeded
  // Fisher-Yates shuffle (std::mt19937_64(seed), bounded draws by rejection, so
  // the same on every standard library): the same seed gives the same output.
  // Returned in voxel order (by cell key), with their planes (the normal is
  // useful for weighting). Throws std::invalid_argument unless spacing > 0 and
  // max_range / spacing < 2^40 (the cell keys stay exact integers).
  struct KeyPoint {
    Eigen::Vector3d point;
    PlanePatch plane;
  };
  std::vector<KeyPoint> SampleKeyPoints(double spacing, size_t max_count, uint64_t seed) const;

 private:
  // The indexed points (in input order) and the KD-tree over them (FLANN),
  // in scan_planes.cc.
  struct Index;

  // NearestPlane without max_plane_rms.
  std::optional<PlanePatch> FitPlane(const Eigen::Vector3d& query, double max_distance) const;

  ScanPlanesOptions options_;
  std::shared_ptr<const Index> index_;  // null when no point is indexed
  double plane_rms_limit_ = 0;
};

}  // namespace colmap_lidar
