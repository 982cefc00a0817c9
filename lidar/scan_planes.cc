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
#include <flann/algorithms/dist.h>
#include <flann/algorithms/kdtree_single_index.h>
#include <flann/util/matrix.h>

#include "lidar/cell_key.h"

namespace colmap_lidar {

// The indexed points, in float, and FLANN's KD-tree over them. The tree reads
// the points in place (no reordered copy; it keeps a pointer and an index per
// point), so both live here and copies of a ScanPlanes share them. Within
// max_range, float keeps a position to a few micrometres: the neighbours are
// found and the planes fitted (in double) on these points.
struct ScanPlanes::Index {
  explicit Index(std::vector<Eigen::Vector3f> points_in)
      : points(std::move(points_in)),
        // Leaves of up to 32 points (PCL's KdTreeFLANN: 15): a search for
        // 20 neighbours reads a few leaves either way, and the nodes (40
        // bytes each) take 4 instead of 10 bytes a point. Reorder false: no
        // second copy of the points.
        tree(flann::Matrix<float>(points.front().data(), points.size(), 3),
             flann::KDTreeSingleIndexParams(32, false)) {
    tree.buildIndex();
  }
  Index(const Index&) = delete;
  Index& operator=(const Index&) = delete;

  std::vector<Eigen::Vector3f> points;  // contiguous: 3 floats per point
  flann::KDTreeSingleIndex<flann::L2_Simple<float>> tree;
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
  if (!(max_plane_rms_quantile > 0 && max_plane_rms_quantile <= 1)) {
    return fail("scan planes max_plane_rms_quantile must be in (0, 1]");
  }
  if (!positive(min_plane_rms_limit)) {
    return fail("scan planes min_plane_rms_limit must be positive");
  }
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
template <typename Vector3>
std::vector<size_t> VoxelRepresentatives(const std::vector<Vector3>& points, double side) {
  std::vector<std::pair<CellKey, size_t>> by_voxel;
  by_voxel.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    if (const std::optional<CellKey> key = CellKeyOf(points[i].template cast<double>(), side)) {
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
    for (size_t j = begin; j < end; ++j) {
      centroid += points[by_voxel[j].second].template cast<double>();
    }
    centroid /= static_cast<double>(end - begin);
    size_t best = by_voxel[begin].second;
    double best_sq = (points[best].template cast<double>() - centroid).squaredNorm();
    for (size_t j = begin + 1; j < end; ++j) {
      const double distance_sq =
          (points[by_voxel[j].second].template cast<double>() - centroid).squaredNorm();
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
  std::vector<Eigen::Vector3d> in_range;
  for (const Eigen::Vector3d& point : points_in_scan) {
    // A non-finite point has a non-finite range and fails both comparisons.
    const double range = point.norm();
    if (range >= options_.min_range && range <= options_.max_range) in_range.push_back(point);
  }
  std::vector<size_t> kept;
  if (options_.index_voxel_size > 0) {
    // Kept in input order, as without thinning.
    kept = VoxelRepresentatives(in_range, options_.index_voxel_size);
    std::sort(kept.begin(), kept.end());
  } else {
    kept.resize(in_range.size());
    for (size_t i = 0; i < kept.size(); ++i) kept[i] = i;
  }
  // An empty scan has no index and no planes (FLANN needs a point).
  if (kept.empty()) return;
  std::vector<Eigen::Vector3f> points;
  points.reserve(kept.size());
  for (size_t i : kept) points.push_back(in_range[i].cast<float>());
  in_range = {};  // freed before the tree is built
  index_ = std::make_shared<const Index>(std::move(points));

  // The scan's own flatness limit: a quantile of the rms of patches at
  // points spread evenly through the index (i * n / m for m samples of n).
  plane_rms_limit_ = options_.max_plane_rms;
  if (options_.max_plane_rms_quantile >= 1) return;
  const size_t n = index_->points.size();
  const size_t num_samples = std::min(n, kPlaneRmsSamples);
  std::vector<double> rms;
  rms.reserve(num_samples);
  for (size_t i = 0; i < num_samples; ++i) {
    const size_t at = i * n / num_samples;  // i < 2000: no overflow
    if (std::optional<PlanePatch> patch = FitPlane(index_->points[at].cast<double>(), 0)) {
      rms.push_back(patch->rms);
    }
  }
  if (rms.empty()) return;
  // The smallest rms at or above the quantile's share of the patches.
  const size_t rank = std::min(
      rms.size() - 1,
      static_cast<size_t>(std::ceil(options_.max_plane_rms_quantile * rms.size())) - 1);
  std::nth_element(rms.begin(), rms.begin() + static_cast<std::ptrdiff_t>(rank), rms.end());
  plane_rms_limit_ =
      std::min(options_.max_plane_rms, std::max(options_.min_plane_rms_limit, rms[rank]));
}

size_t ScanPlanes::NumPoints() const { return index_ ? index_->points.size() : 0; }

std::optional<PlanePatch> ScanPlanes::NearestPlane(const Eigen::Vector3d& query,
                                                   double max_distance) const {
  std::optional<PlanePatch> patch = FitPlane(query, max_distance);
  if (patch && patch->rms > options_.max_plane_rms) return std::nullopt;
  return patch;
}

std::optional<PlanePatch> ScanPlanes::FitPlane(const Eigen::Vector3d& query,
                                               double max_distance) const {
  if (!index_ || !query.allFinite() || !(max_distance >= 0)) return std::nullopt;
  // Every indexed point is within max_range of the sensor and every neighbour
  // of a patch within max_patch_radius of the query: a farther query has no
  // patch (and its coordinates might not even fit in a float).
  if (!(query.norm() <= options_.max_range + options_.max_patch_radius)) return std::nullopt;

  const std::vector<Eigen::Vector3f>& points = index_->points;
  const int k =
      static_cast<int>(std::min(static_cast<size_t>(options_.num_neighbours), points.size()));
  if (k < 3) return std::nullopt;
  // The tree only reads its nodes and points during a search (FLANN's
  // single-index k-NN on one core, its result set local to the call):
  // concurrent calls are safe with these per-call vectors. Exact search
  // (unlimited checks, eps 0).
  std::vector<size_t> neighbours(static_cast<size_t>(k));
  std::vector<float> squared_distances(static_cast<size_t>(k));
  Eigen::Vector3f query_point = query.cast<float>();
  flann::Matrix<float> query_matrix(query_point.data(), 1, 3);
  flann::Matrix<size_t> neighbour_matrix(neighbours.data(), 1, neighbours.size());
  flann::Matrix<float> distance_matrix(squared_distances.data(), 1, squared_distances.size());
  flann::SearchParams search(flann::FLANN_CHECKS_UNLIMITED, 0.0f, true);  // sorted
  if (index_->tree.knnSearch(query_matrix, neighbour_matrix, distance_matrix,
                             static_cast<size_t>(k), search) != k) {
    return std::nullopt;
  }

  // Distances again in double: the float ones would blur the thresholds.
  double nearest_sq = std::numeric_limits<double>::infinity();
  double farthest_sq = 0;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (const size_t i : neighbours) {
    const Eigen::Vector3d point = points[i].cast<double>();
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
  for (const size_t i : neighbours) {
    const Eigen::Vector3d d = points[i].cast<double>() - center;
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
  return patch;
}

std::vector<ScanPlanes::KeyPoint> ScanPlanes::SampleKeyPoints(double spacing, size_t max_count,
                                                              uint64_t seed) const {
  if (!(spacing > 0) || !(options_.max_range / spacing < std::ldexp(1.0, 40))) {
    throw std::invalid_argument("key point spacing must be positive with max_range / spacing "
                                "below 2^40, got " + std::to_string(spacing) + " m");
  }
  if (!index_ || max_count == 0) return {};
  const std::vector<Eigen::Vector3f>& points = index_->points;

  // 1. Thinning: one candidate per voxel, the point nearest its centroid.
  const std::vector<size_t> candidates = VoxelRepresentatives(points, spacing);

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
    const Eigen::Vector3d point = points[candidates[order[i]]].cast<double>();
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
    key_points.push_back({points[candidates[position]].cast<double>(), plane});
  }
  return key_points;
}

}  // namespace colmap_lidar
