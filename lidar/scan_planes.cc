#include "lidar/scan_planes.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>

#include <Eigen/Eigenvalues>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include "lidar/cell_key.h"

namespace colmap_lidar {

// PCL's KD-tree over the indexed points, in float (PCL's point type); the
// planes are fitted to the double points it indexes by position.
struct ScanPlanes::Index {
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
};

namespace {

// A patch whose second-smallest spread is below this fraction of its largest
// has its points on one line (to rounding): any direction across the line
// fits with zero rms, so the PCA normal would be arbitrary.
constexpr double kMinPlanarSpreadRatio = 1e-6;

// The shuffle's draws come from mt19937_64 itself, not from
// std::uniform_int_distribution or std::shuffle, whose use of the generator
// each standard library defines its own way: the same seed then picks the same
// key points everywhere.
uint64_t UniformBelow(uint64_t n, std::mt19937_64* rng) {
  // Draws at or above the largest multiple of n are redrawn, so every residue
  // is equally likely.
  const uint64_t max = std::numeric_limits<uint64_t>::max();
  const uint64_t limit = max - max % n;
  uint64_t draw = 0;
  do {
    draw = (*rng)();
  } while (draw >= limit);
  return draw % n;
}


}  // namespace

bool ScanPlanesOptions::Check(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error) *error = message;
    return false;
  };
  auto positive = [](double value) { return value > 0 && std::isfinite(value); };
  if (num_neighbours < 3) return fail("scan planes num_neighbours must be at least 3");
  if (!positive(max_patch_radius)) return fail("scan planes max_patch_radius must be positive");
  if (!positive(max_plane_rms)) return fail("scan planes max_plane_rms must be positive");
  if (!(min_spread_ratio >= 0 && min_spread_ratio < 1)) {
    return fail("scan planes min_spread_ratio must be in [0, 1)");
  }
  if (!positive(min_range)) return fail("scan planes min_range must be positive");
  if (!positive(max_range)) return fail("scan planes max_range must be positive");
  if (!(min_range < max_range)) return fail("scan planes min_range must be below max_range");
  if (!(index_voxel_size >= 0 && index_voxel_size < max_patch_radius) ||
      (index_voxel_size > 0 && !(max_range / index_voxel_size < std::ldexp(1.0, 40)))) {
    return fail("scan planes index_voxel_size must be in [0, max_patch_radius)");
  }
  return true;
}

namespace {

ScanPlanesOptions CheckedOptions(const ScanPlanesOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  return options;
}

// One point per voxel of side `side` (voxel floor(p / side)): the indices of
// the points nearest their voxel's centroid (the lowest index among equally
// near ones), in voxel order. A point whose voxel has no key (not finite, or
// beyond int32 cells) is left out.
std::vector<size_t> VoxelRepresentatives(const std::vector<Eigen::Vector3d>& points,
                                         double side) {
  std::vector<std::pair<CellKey, size_t>> by_voxel;
  by_voxel.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    if (const std::optional<CellKey> key = CellKeyOf(points[i], side)) {
      by_voxel.emplace_back(*key, i);
    }
  }
  std::sort(by_voxel.begin(), by_voxel.end(), [](const auto& a, const auto& b) {
    if (a.first != b.first) return CellKeyLess()(a.first, b.first);
    return a.second < b.second;
  });
  std::vector<size_t> representatives;
  for (size_t begin = 0; begin < by_voxel.size();) {
    size_t end = begin + 1;
    while (end < by_voxel.size() && by_voxel[end].first == by_voxel[begin].first) ++end;
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (size_t j = begin; j < end; ++j) centroid += points[by_voxel[j].second];
    centroid /= static_cast<double>(end - begin);
    size_t best = by_voxel[begin].second;
    double best_sq = (points[best] - centroid).squaredNorm();
    for (size_t j = begin + 1; j < end; ++j) {
      const double distance_sq = (points[by_voxel[j].second] - centroid).squaredNorm();
      if (distance_sq < best_sq) {  // strict: the lowest index wins a tie
        best = by_voxel[j].second;
        best_sq = distance_sq;
      }
    }
    representatives.push_back(best);
    begin = end;
  }
  return representatives;
}

}  // namespace

ScanPlanes::ScanPlanes(const std::vector<Eigen::Vector3d>& points_in_scan,
                       const ScanPlanesOptions& options)
    : options_(CheckedOptions(options)) {
  for (const Eigen::Vector3d& point : points_in_scan) {
    // A non-finite point has a non-finite range and fails both comparisons.
    const double range = point.norm();
    if (range >= options_.min_range && range <= options_.max_range) points_.push_back(point);
  }
  if (options_.index_voxel_size > 0) {
    // Kept in input order, as without thinning.
    std::vector<size_t> kept = VoxelRepresentatives(points_, options_.index_voxel_size);
    std::sort(kept.begin(), kept.end());
    std::vector<Eigen::Vector3d> thinned;
    thinned.reserve(kept.size());
    for (size_t i : kept) thinned.push_back(points_[i]);
    points_ = std::move(thinned);
  } else {
    points_.shrink_to_fit();
  }
  // PCL reports an error (and builds nothing) for an empty cloud: an empty
  // scan has no index and no planes.
  if (points_.empty()) return;
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  cloud->reserve(points_.size());
  for (const Eigen::Vector3d& point : points_) {
    // Within max_range, float keeps the position to well under a micrometre
    // per 10 m: enough to find neighbours, which are then fitted in double.
    cloud->push_back(pcl::PointXYZ(static_cast<float>(point.x()), static_cast<float>(point.y()),
                                   static_cast<float>(point.z())));
  }
  auto index = std::make_shared<Index>();
  index->tree.setInputCloud(cloud);  // exact search: epsilon 0, results sorted
  index_ = std::move(index);
}

size_t ScanPlanes::NumPoints() const { return points_.size(); }

std::optional<PlanePatch> ScanPlanes::NearestPlane(const Eigen::Vector3d& query,
                                                   double max_distance) const {
  if (!index_ || !query.allFinite() || !(max_distance >= 0)) return std::nullopt;
  // Every indexed point is within max_range of the sensor and every neighbour
  // of a patch within max_patch_radius of the query: a farther query has no
  // patch (and its coordinates might not even fit in a float).
  if (!(query.norm() <= options_.max_range + options_.max_patch_radius)) return std::nullopt;

  const int k =
      static_cast<int>(std::min(static_cast<size_t>(options_.num_neighbours), points_.size()));
  if (k < 3) return std::nullopt;
  // The tree only reads its nodes during a search (FLANN's single-index k-NN
  // on one core, scratch space on the stack of the call): concurrent calls
  // are safe with these per-call result vectors.
  pcl::Indices neighbours;
  std::vector<float> squared_distances;
  const pcl::PointXYZ query_point(static_cast<float>(query.x()), static_cast<float>(query.y()),
                                  static_cast<float>(query.z()));
  if (index_->tree.nearestKSearch(query_point, static_cast<unsigned int>(k), neighbours,
                                  squared_distances) != k) {
    return std::nullopt;
  }

  // Distances again in double: the float ones would blur the thresholds.
  double nearest_sq = std::numeric_limits<double>::infinity();
  double farthest_sq = 0;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (const pcl::index_t i : neighbours) {
    const Eigen::Vector3d& point = points_[static_cast<size_t>(i)];
    const double distance_sq = (point - query).squaredNorm();
    nearest_sq = std::min(nearest_sq, distance_sq);
    farthest_sq = std::max(farthest_sq, distance_sq);
    center += point;
  }
  if (nearest_sq > max_distance * max_distance) return std::nullopt;
  if (farthest_sq > options_.max_patch_radius * options_.max_patch_radius) return std::nullopt;
  center /= k;

  // Covariance about the centroid (two passes: no cancellation for points
  // far from the sensor).
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const pcl::index_t i : neighbours) {
    const Eigen::Vector3d d = points_[static_cast<size_t>(i)] - center;
    covariance.noalias() += d * d.transpose();
  }
  covariance /= k;
  // Eigenvalues in increasing order. The iterative solver, not the closed
  // form: flat patches have one eigenvalue far below the others, which the
  // closed form resolves poorly.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  if (solver.info() != Eigen::Success) return std::nullopt;
  const Eigen::Vector3d& eigenvalues = solver.eigenvalues();
  const double spread_ratio = std::max(kMinPlanarSpreadRatio, options_.min_spread_ratio);
  if (!(eigenvalues(1) > spread_ratio * spread_ratio * eigenvalues(2))) {
    return std::nullopt;
  }
  PlanePatch patch;
  patch.center = center;
  patch.normal = solver.eigenvectors().col(0).normalized();
  if (patch.normal.dot(center) > 0) patch.normal = -patch.normal;  // towards the sensor
  // The mean squared distance of the points to the plane through the
  // centroid with normal n is n^T C n: the smallest eigenvalue.
  patch.rms = std::sqrt(std::max(0.0, eigenvalues(0)));
  patch.num_points = k;
  if (patch.rms > options_.max_plane_rms) return std::nullopt;
  return patch;
}

std::vector<ScanPlanes::KeyPoint> ScanPlanes::SampleKeyPoints(double spacing, size_t max_count,
                                                              uint64_t seed) const {
  if (!(spacing > 0) || !(options_.max_range / spacing < std::ldexp(1.0, 40))) {
    throw std::invalid_argument("key point spacing must be positive with max_range / spacing "
                                "below 2^40, got " + std::to_string(spacing) + " m");
  }
  if (points_.empty() || max_count == 0) return {};

  // 1. Thinning: one candidate per voxel, the point nearest its centroid.
  const std::vector<size_t> candidates = VoxelRepresentatives(points_, spacing);

  // 2. Planes, candidates visited in a seeded random order (a Fisher-Yates
  //    shuffle drawn as it goes) until max_count have one. The first max_count
  //    with a plane in a uniform random order are a uniform random subset of
  //    all candidates with a plane, as filtering everything and then
  //    shuffling would give, without fitting planes that are not kept. When
  //    nothing is capped every candidate is visited and the order does not
  //    matter.
  std::mt19937_64 rng(seed);
  std::vector<size_t> order(candidates.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::vector<std::pair<size_t, PlanePatch>> kept;  // (position in candidates, plane)
  for (size_t i = 0; i < order.size() && kept.size() < max_count; ++i) {
    std::swap(order[i], order[i + UniformBelow(order.size() - i, &rng)]);
    const Eigen::Vector3d& point = points_[candidates[order[i]]];
    if (std::optional<PlanePatch> plane = NearestPlane(point, spacing)) {
      kept.emplace_back(order[i], *plane);
    }
  }

  // 3. Back in voxel order: the output reads spatially, whatever the seed.
  std::sort(kept.begin(), kept.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<KeyPoint> key_points;
  key_points.reserve(kept.size());
  for (const auto& [position, plane] : kept) {
    key_points.push_back({points_[candidates[position]], plane});
  }
  return key_points;
}

}  // namespace colmap_lidar
