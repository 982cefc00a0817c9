#include "sfm/image_consistency.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <map>
#include <mutex>
#include <ostream>
#include <stdexcept>

#include "base/parallel.h"
#include "lidar/scan_io.h"
#include "sfm/descriptor_cosines.h"

namespace colmap_lidar {

bool ImageConsistencyOptions::Check(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = "image check: " + message;
    return false;
  };
  if (!(depth_cell_px >= 1 && depth_cell_px <= 64)) return fail("depth_cell_px must be in [1, 64]");
  if (!(max_relative_depth_spread > 0)) return fail("max_relative_depth_spread must be positive");
  if (!(occlusion_margin >= 0)) return fail("occlusion_margin must not be negative");
  if (!(base_radius_px > 0 && max_radius_px >= base_radius_px)) {
    return fail("base_radius_px must be positive and at most max_radius_px");
  }
  if (!(translation_uncertainty_m >= 0 && relative_translation_uncertainty >= 0)) {
    return fail("the translation uncertainties must not be negative");
  }
  if (!(max_descriptor_angle > 0 && max_descriptor_angle < M_PI) ||
      !(max_repeat_angle > 0 && max_repeat_angle < M_PI)) {
    return fail("max_descriptor_angle and max_repeat_angle must be in (0, pi)");
  }
  if (!(repeat_min_distance_px >= 0) || max_conflict_searches < 0 || min_conflicts < 0 ||
      min_covisible < 1) {
    return fail("repeat_min_distance_px, max_conflict_searches and min_conflicts must not be "
                "negative, min_covisible at least 1");
  }
  if (!(max_conflict_ratio >= 0)) return fail("max_conflict_ratio must not be negative");
  if (!(min_conflict_rate >= 0 && min_conflict_rate <= 1)) {
    return fail("min_conflict_rate must be in [0, 1]");
  }
  if (cells_x < 1 || cells_y < 1 || min_cells < 1 || !(min_expected_per_cell > 0)) {
    return fail("cells_x, cells_y and min_cells must be at least 1, min_expected_per_cell positive");
  }
  if (!(dead_cell_rate >= 0 && dead_cell_rate <= 1) ||
      !(max_dead_cell_fraction >= 0 && max_dead_cell_fraction <= 1)) {
    return fail("dead_cell_rate and max_dead_cell_fraction must be in [0, 1]");
  }
  if (!(min_distinct_rate >= 0 && min_distinct_rate <= 1)) {
    return fail("min_distinct_rate must be in [0, 1]");
  }
  if (!(min_distinct_to_repeated >= 0) || !(min_distinct_to_repeated_any_share >= 0)) {
    return fail("min_distinct_to_repeated and min_distinct_to_repeated_any_share must not be "
                "negative");
  }
  if (repeat_compare_stations < 0) {
    return fail("repeat_compare_stations must not be negative");
  }
  if (min_repeated_covisible < 0 || !(min_repeated_share >= 0 && min_repeated_share <= 1)) {
    return fail("min_repeated_covisible must not be negative, min_repeated_share in [0, 1]");
  }
  return true;
}

DepthImage::DepthImage(const Camera& camera, const std::vector<Eigen::Vector3d>& points_in_cam,
                       double cell_px)
    : cols_(static_cast<int>(std::ceil(static_cast<double>(camera.width) / cell_px))),
      rows_(static_cast<int>(std::ceil(static_cast<double>(camera.height) / cell_px))),
      cell_px_(cell_px),
      depth_(static_cast<size_t>(cols_) * static_cast<size_t>(rows_), 0.0f) {
  for (const Eigen::Vector3d& p : points_in_cam) {
    if (!(p.z() > 0.05) || !p.allFinite()) continue;
    const Eigen::Vector2d pixel = camera.ImgFromCam(p.hnormalized());
    if (!pixel.allFinite()) continue;
    const int c = static_cast<int>(std::floor(pixel.x() / cell_px_));
    const int r = static_cast<int>(std::floor(pixel.y() / cell_px_));
    if (c < 0 || r < 0 || c >= cols_ || r >= rows_) continue;
    float& d = depth_[static_cast<size_t>(r) * cols_ + c];
    const float z = static_cast<float>(p.z());
    if (d == 0 || z < d) d = z;
  }
}

double DepthImage::NearestAt(const Eigen::Vector2d& pixel) const {
  const int c = static_cast<int>(std::floor(pixel.x() / cell_px_));
  const int r = static_cast<int>(std::floor(pixel.y() / cell_px_));
  if (c < 0 || r < 0 || c >= cols_ || r >= rows_) return 0;
  return depth_[static_cast<size_t>(r) * cols_ + c];
}

double DepthImage::DepthAt(const Eigen::Vector2d& pixel, double max_relative_spread) const {
  const int c0 = static_cast<int>(std::floor(pixel.x() / cell_px_));
  const int r0 = static_cast<int>(std::floor(pixel.y() / cell_px_));
  double lo = 0, hi = 0, sum = 0;
  int n = 0;
  for (int r = r0 - 1; r <= r0 + 1; ++r) {
    for (int c = c0 - 1; c <= c0 + 1; ++c) {
      if (c < 0 || r < 0 || c >= cols_ || r >= rows_) continue;
      const double d = depth_[static_cast<size_t>(r) * cols_ + c];
      if (d <= 0) continue;
      lo = n == 0 ? d : std::min(lo, d);
      hi = n == 0 ? d : std::max(hi, d);
      sum += d;
      ++n;
    }
  }
  if (n == 0 || hi - lo > max_relative_spread * lo) return 0;
  return sum / n;
}

void ImageFeatures::BuildBuckets(double width, double height) {
  bucket_cols = std::max(1, static_cast<int>(std::ceil(width / bucket_px)));
  bucket_rows = std::max(1, static_cast<int>(std::ceil(height / bucket_px)));
  buckets.assign(static_cast<size_t>(bucket_cols) * bucket_rows, {});
  for (size_t k = 0; k < keypoints.size(); ++k) {
    const int c = std::clamp(static_cast<int>(keypoints[k].x() / bucket_px), 0, bucket_cols - 1);
    const int r = std::clamp(static_cast<int>(keypoints[k].y() / bucket_px), 0, bucket_rows - 1);
    buckets[static_cast<size_t>(r) * bucket_cols + c].push_back(static_cast<uint32_t>(k));
  }
}

double ImageFeatures::NearestDescriptorAngle(const Eigen::Vector2d& center, double radius,
                                             const uint8_t* descriptor,
                                             float inverse_norm) const {
  double best = 10;
  if (inverse_norm == 0 || buckets.empty()) return best;
  const int c0 = std::max(0, static_cast<int>((center.x() - radius) / bucket_px));
  const int c1 = std::min(bucket_cols - 1, static_cast<int>((center.x() + radius) / bucket_px));
  const int r0 = std::max(0, static_cast<int>((center.y() - radius) / bucket_px));
  const int r1 = std::min(bucket_rows - 1, static_cast<int>((center.y() + radius) / bucket_px));
  const double radius_sq = radius * radius;
  double best_cos = -2;
  for (int r = r0; r <= r1; ++r) {
    for (int c = c0; c <= c1; ++c) {
      for (uint32_t k : buckets[static_cast<size_t>(r) * bucket_cols + c]) {
        const Eigen::Vector2d d = keypoints[k].cast<double>() - center;
        if (d.squaredNorm() > radius_sq || inverse_norms[k] == 0) continue;
        const uint8_t* other = &descriptors[static_cast<size_t>(k) * 128];
        int dot = 0;
        for (int e = 0; e < 128; ++e) dot += static_cast<int>(descriptor[e]) * other[e];
        best_cos = std::max(best_cos, dot * static_cast<double>(inverse_norm) * inverse_norms[k]);
      }
    }
  }
  if (best_cos > -2) best = std::acos(std::clamp(best_cos, -1.0, 1.0));
  return best;
}

namespace {

// The unit descriptors of `features` as the columns of a 128 x n matrix: of
// the keypoints `indices`, all of them when null. Cosines between two sets
// are then one matrix product.
Eigen::MatrixXf UnitDescriptors(const ImageFeatures& features, const std::vector<size_t>* indices) {
  const size_t n = indices ? indices->size() : features.keypoints.size();
  Eigen::MatrixXf unit(128, static_cast<Eigen::Index>(n));
  for (size_t c = 0; c < n; ++c) {
    const size_t k = indices ? (*indices)[c] : c;
    for (int e = 0; e < 128; ++e) {
      unit(e, static_cast<Eigen::Index>(c)) =
          features.descriptors[k * 128 + static_cast<size_t>(e)] * features.inverse_norms[k];
    }
  }
  return unit;
}

// Calls visit(a, cosines) for every column a of `unit` with its cosines
// against every column of `other_unit`, contiguous in memory (a column of
// other_unit^T * block: scanning a row of the transposed product instead
// strode through memory and took as long as the product itself): one
// matrix product per block of 512 columns, so that memory stays bounded.
template <typename Visit>
void ForEachCosineRow(const Eigen::MatrixXf& unit, const Eigen::MatrixXf& other_unit,
                      Visit&& visit) {
  constexpr Eigen::Index kBlock = 512;
  const Eigen::Index n = unit.cols();
  Eigen::MatrixXf cosines(other_unit.cols(), std::min(kBlock, n));
  for (Eigen::Index start = 0; start < n; start += kBlock) {
    const Eigen::Index cols = std::min(kBlock, n - start);
    DescriptorCosines(other_unit.data(), other_unit.cols(), unit.data() + start * unit.rows(),
                      cols, cosines.data());
    for (Eigen::Index c = 0; c < cols; ++c) visit(static_cast<size_t>(start + c), cosines.col(c));
  }
}

}  // namespace

void ImageFeatures::FindRepeated(double min_distance_px, double max_angle) {
  const double min_cos = std::cos(max_angle);
  const double min_distance_sq = min_distance_px * min_distance_px;
  repeated.assign(keypoints.size(), 0);
  const Eigen::MatrixXf unit = UnitDescriptors(*this, nullptr);
  ForEachCosineRow(unit, unit, [&](size_t a, const auto& cosines) {
    for (Eigen::Index b = 0; b < cosines.size(); ++b) {
      if (cosines(b) <= min_cos || static_cast<size_t>(b) == a) continue;
      if ((keypoints[a] - keypoints[static_cast<size_t>(b)]).squaredNorm() <= min_distance_sq) {
        continue;
      }
      repeated[a] = 1;
      break;
    }
  });
}

std::vector<uint8_t> ImageFeatures::LookAlikesIn(const ImageFeatures& other,
                                                 double min_distance_px, double max_angle) const {
  return LookAlikesBothWays(other, min_distance_px, max_angle).first;
}

std::pair<std::vector<uint8_t>, std::vector<uint8_t>> ImageFeatures::LookAlikesBothWays(
    const ImageFeatures& other, double min_distance_px, double max_angle) const {
  const float min_cos = static_cast<float>(std::cos(max_angle));
  const float min_distance_sq = static_cast<float>(min_distance_px * min_distance_px);
  std::vector<uint8_t> here(keypoints.size(), 0), there(other.keypoints.size(), 0);
  if (keypoints.empty() || other.keypoints.empty()) return {here, there};
  // The first look-alike of each of other's keypoints among ours, in the
  // order of our keypoints (the columns come in that order).
  std::vector<int64_t> first_here(other.keypoints.size(), -1);
  ForEachCosineRow(UnitDescriptors(*this, nullptr), UnitDescriptors(other, nullptr),
                   [&](size_t a, const auto& cosines) {
                     Eigen::Index first = -1;
                     for (Eigen::Index b = 0; b < cosines.size(); ++b) {
                       if (cosines(b) <= min_cos) continue;
                       const size_t ub = static_cast<size_t>(b);
                       // Ours for other's keypoint b.
                       if (first_here[ub] < 0) {
                         first_here[ub] = static_cast<int64_t>(a);
                         there[ub] = 1;
                       } else if (there[ub] == 1 &&
                                  (keypoints[a] -
                                   keypoints[static_cast<size_t>(first_here[ub])])
                                          .squaredNorm() > min_distance_sq) {
                         there[ub] = 2;
                       }
                       // Other's for our keypoint a.
                       if (first < 0) {
                         first = b;
                         here[a] = 1;
                       } else if (here[a] == 1 &&
                                  (other.keypoints[ub] -
                                   other.keypoints[static_cast<size_t>(first)])
                                          .squaredNorm() > min_distance_sq) {
                         here[a] = 2;
                       }
                     }
                   });
  return {std::move(here), std::move(there)};
}

size_t StationImageEvidence::NumUsableStations() const {
  size_t n = 0;
  for (const auto& views : stations) n += (views[0].usable || views[1].usable) ? 1 : 0;
  return n;
}

namespace {

ImageFeatures ReadFeatures(const Database& database, uint32_t image_id, const Camera& camera) {
  ImageFeatures features;
  features.image_id = image_id;
  const std::vector<Keypoint> keypoints = database.ReadKeypoints(image_id);
  const Database::Descriptors descriptors = database.ReadDescriptors(image_id);
  if (descriptors.rows != keypoints.size() || descriptors.cols != 128) return features;
  features.keypoints.reserve(keypoints.size());
  for (const Keypoint& k : keypoints) features.keypoints.emplace_back(k.x, k.y);
  features.descriptors = descriptors.data;
  features.inverse_norms.resize(keypoints.size());
  for (size_t k = 0; k < keypoints.size(); ++k) {
    double sq = 0;
    for (int e = 0; e < 128; ++e) {
      const double v = features.descriptors[k * 128 + static_cast<size_t>(e)];
      sq += v * v;
    }
    features.inverse_norms[k] = sq > 0 ? static_cast<float>(1.0 / std::sqrt(sq)) : 0.0f;
  }
  features.BuildBuckets(static_cast<double>(camera.width), static_cast<double>(camera.height));
  return features;
}

}  // namespace

void MarkRepeatedAcrossStations(const std::vector<std::vector<size_t>>& partners,
                                const ImageConsistencyOptions& options, int num_threads,
                                StationImageEvidence* evidence) {
  if (options.repeat_compare_stations <= 0) return;
  const size_t n = evidence->stations.size();
  if (partners.size() != n) {
    throw std::invalid_argument("image check: " + std::to_string(partners.size()) +
                                " lists of match partners for " + std::to_string(n) +
                                " stations");
  }
  for (const auto& list : partners) {
    for (size_t other : list) {
      if (other >= n) throw std::invalid_argument("image check: a match partner out of range");
    }
  }
  // Each image against the same camera's image of its first
  // repeat_compare_stations partners with features. Where two stations
  // compare with each other, one product of their descriptors serves both.
  struct Comparison {
    size_t s, t;
    int camera;
    bool for_s = false, for_t = false;  // which side's marks it gives
  };
  std::vector<Comparison> comparisons;
  std::map<std::array<size_t, 3>, size_t> index_of;  // (min, max, camera) -> comparison
  for (size_t s = 0; s < n; ++s) {
    for (int c : {kLeftCamera, kRightCamera}) {
      if (evidence->stations[s][c].features.keypoints.empty()) continue;
      size_t compared = 0;
      for (size_t other_station : partners[s]) {
        if (compared == static_cast<size_t>(options.repeat_compare_stations)) break;
        if (evidence->stations[other_station][c].features.keypoints.empty()) continue;
        ++compared;
        const std::array<size_t, 3> key = {std::min(s, other_station),
                                           std::max(s, other_station), static_cast<size_t>(c)};
        auto [it, added] = index_of.emplace(key, comparisons.size());
        if (added) comparisons.push_back({key[0], key[1], c});
        Comparison& comparison = comparisons[it->second];
        (s == comparison.s ? comparison.for_s : comparison.for_t) = true;
      }
    }
  }
  std::vector<std::pair<std::vector<uint8_t>, std::vector<uint8_t>>> found(comparisons.size());
  ParallelFor(comparisons.size(), num_threads, [&](size_t k) {
    const Comparison& comparison = comparisons[k];
    const ImageFeatures& a = evidence->stations[comparison.s][comparison.camera].features;
    const ImageFeatures& b = evidence->stations[comparison.t][comparison.camera].features;
    found[k] = a.LookAlikesBothWays(b, options.repeat_min_distance_px, options.max_repeat_angle);
  });
  // Marked after every product is done (they read no marks), in one thread.
  auto mark = [&](const std::vector<uint8_t>& look_alikes, size_t station, int camera) {
    std::vector<uint8_t>& repeated = evidence->stations[station][camera].features.repeated;
    if (repeated.size() != look_alikes.size()) return;  // FindRepeated not run on it
    for (size_t a = 0; a < look_alikes.size(); ++a) repeated[a] |= look_alikes[a] == 2 ? 1 : 0;
  };
  for (size_t k = 0; k < comparisons.size(); ++k) {
    const Comparison& comparison = comparisons[k];
    if (comparison.for_s) mark(found[k].first, comparison.s, comparison.camera);
    if (comparison.for_t) mark(found[k].second, comparison.t, comparison.camera);
  }
}

std::vector<std::vector<size_t>> MatchPartners(const Database& database,
                                               const StationSet& stations) {
  // Every geometry counts, also one marked DEGENERATE by filter_pairs: a
  // rejected pair's matches are the look-alikes this is for. The images'
  // stations from `stations` itself (callers may leave station_of_image
  // empty, as Table I's reordered set does).
  const size_t n = stations.stations.size();
  std::map<uint32_t, size_t> station_of_image;
  for (size_t s = 0; s < n; ++s) {
    for (int c : {kLeftCamera, kRightCamera}) {
      const auto id = stations.stations[s].image_id(static_cast<StationCamera>(c));
      if (id) station_of_image[*id] = s;
    }
  }
  std::vector<std::map<size_t, size_t>> inliers(n);
  for (const TwoViewGeometryRow& row : database.ReadAllTwoViewGeometries()) {
    const auto a = station_of_image.find(row.image_id1);
    const auto b = station_of_image.find(row.image_id2);
    if (a == station_of_image.end() || b == station_of_image.end() || a->second == b->second) {
      continue;
    }
    const size_t count = row.geometry.inlier_matches.size();
    inliers[a->second][b->second] += count;
    inliers[b->second][a->second] += count;
  }
  std::vector<std::vector<size_t>> partners(n);
  for (size_t s = 0; s < n; ++s) {
    std::vector<std::pair<size_t, size_t>> ranked;  // (count, station)
    for (const auto& [other, count] : inliers[s]) {
      if (count > 0) ranked.emplace_back(count, other);
    }
    std::sort(ranked.begin(), ranked.end(), [](const auto& x, const auto& y) {
      return x.first != y.first ? x.first > y.first : x.second < y.second;
    });
    for (const auto& entry : ranked) partners[s].push_back(entry.second);
  }
  return partners;
}


StationImageEvidence BuildStationImageEvidence(const Database& database,
                                               const StationSet& stations, const StereoRig& rig,
                                               const Rigid3d& lidar_from_rig,
                                               const ImageConsistencyOptions& options,
                                               int num_threads, std::ostream* log) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  StationImageEvidence evidence;
  evidence.rig = rig;
  evidence.stations.resize(stations.stations.size());
  const std::array<const Camera*, 2> cameras = {&rig.left, &rig.right};
  // SQLite connections are not shared across threads: features read first.
  for (size_t s = 0; s < stations.stations.size(); ++s) {
    const Station& station = stations.stations[s];
    if (!station.has_scan()) continue;
    for (int c : {kLeftCamera, kRightCamera}) {
      const auto id = station.image_id(static_cast<StationCamera>(c));
      if (id) evidence.stations[s][c].features = ReadFeatures(database, *id, *cameras[c]);
    }
  }
  ParallelFor(stations.stations.size(), num_threads, [&](size_t s) {
    for (auto& view : evidence.stations[s]) {
      if (!view.features.keypoints.empty()) {
        view.features.FindRepeated(options.repeat_min_distance_px, options.max_repeat_angle);
      }
    }
  });
  if (options.repeat_compare_stations > 0) {
    MarkRepeatedAcrossStations(MatchPartners(database, stations), options, num_threads, &evidence);
  }
  BuildDepthImages(stations, lidar_from_rig, options, num_threads, log, &evidence);
  return evidence;
}

void ReleaseDescriptors(StationImageEvidence* evidence) {
  for (auto& views : evidence->stations) {
    for (StationImageEvidence::View& view : views) {
      std::vector<uint8_t>().swap(view.features.descriptors);
    }
  }
  evidence->descriptors_released = true;
}

void ReloadDescriptors(const Database& database, StationImageEvidence* evidence) {
  if (!evidence->descriptors_released) return;
  for (auto& views : evidence->stations) {
    for (StationImageEvidence::View& view : views) {
      ImageFeatures& features = view.features;
      if (features.keypoints.empty()) continue;
      Database::Descriptors descriptors = database.ReadDescriptors(features.image_id);
      if (descriptors.rows != features.keypoints.size() || descriptors.cols != 128) {
        throw std::runtime_error(
            "image check: the descriptors of image " + std::to_string(features.image_id) +
            " changed in the database while the mapper ran (" + std::to_string(descriptors.rows) +
            " rows of " + std::to_string(descriptors.cols) + " for " +
            std::to_string(features.keypoints.size()) + " keypoints)");
      }
      features.descriptors = std::move(descriptors.data);
    }
  }
  evidence->descriptors_released = false;
}

void BuildDepthImages(const StationSet& stations, const Rigid3d& lidar_from_rig,
                      const ImageConsistencyOptions& options, int num_threads, std::ostream* log,
                      StationImageEvidence* evidence) {
  if (evidence->stations.size() != stations.stations.size()) {
    throw std::invalid_argument("image check: evidence of " +
                                std::to_string(evidence->stations.size()) + " stations for " +
                                std::to_string(stations.stations.size()));
  }
  std::vector<std::string> problems(stations.stations.size());
  const Rigid3d rig_from_lidar = lidar_from_rig.Inverse();
  const std::array<Rigid3d, 2> cam_from_rig = {Rigid3d(), evidence->rig.right_from_left};
  const std::array<const Camera*, 2> cameras = {&evidence->rig.left, &evidence->rig.right};
  std::atomic<size_t> done{0};
  std::mutex log_mutex;
  ParallelFor(stations.stations.size(), num_threads, [&](size_t s) {
    const Station& station = stations.stations[s];
    if (!station.has_scan()) return;
    try {
      const PointCloud cloud = ReadScan(station.lidar_path);
      for (int c : {kLeftCamera, kRightCamera}) {
        StationImageEvidence::View& view = evidence->stations[s][c];
        view.usable = false;
        if (view.features.keypoints.empty()) continue;
        const Rigid3d cam_from_lidar = cam_from_rig[c] * rig_from_lidar;
        std::vector<Eigen::Vector3d> points;
        points.reserve(cloud.points.size());
        for (const Eigen::Vector3d& p : cloud.points) {
          if (p.allFinite()) points.push_back(cam_from_lidar * p);
        }
        view.depth = DepthImage(*cameras[c], points, options.depth_cell_px);
        view.usable = true;
      }
    } catch (const std::exception& e) {
      problems[s] = e.what();
      for (auto& view : evidence->stations[s]) view.usable = false;
    }
    const size_t n = ++done;
    if (log && (n % 50 == 0 || n == stations.stations.size())) {
      std::lock_guard<std::mutex> lock(log_mutex);
      *log << "image check: depth images of " << n << " of " << stations.stations.size()
           << " stations\n";
    }
  });
  evidence->warnings.clear();
  for (const std::string& problem : problems) {
    if (!problem.empty()) {
      evidence->warnings.push_back("unusable scan, its station takes no part in the image check: " +
                                   problem);
    }
  }
}

namespace {

struct Counts {
  // Distinctive keypoints per cell of the source image (row-major).
  std::vector<int> cell_covisible, cell_confirmed;
  size_t distinct_covisible = 0, distinct_confirmed = 0, distinct_searched = 0,
         distinct_conflicting = 0, repeated_covisible = 0, repeated_confirmed = 0;
};

// Station i's keypoints of one camera carried into station j's image of the
// same camera, counted.
void CountOneWay(const StationImageEvidence::View& source, const StationImageEvidence::View& target,
                 const Camera& camera, const Rigid3d& cam_j_from_cam_i,
                 const ImageConsistencyOptions& options, Counts* counts) {
  const double width = static_cast<double>(camera.width);
  const double height = static_cast<double>(camera.height);
  const double focal = camera.MeanFocalLength();
  const double motion_uncertainty = options.translation_uncertainty_m +
                                    options.relative_translation_uncertainty *
                                        cam_j_from_cam_i.translation.norm();
  counts->cell_covisible.assign(static_cast<size_t>(options.cells_x * options.cells_y), 0);
  counts->cell_confirmed = counts->cell_covisible;
  const ImageFeatures& features = source.features;
  struct Unconfirmed {
    size_t keypoint;
    Eigen::Vector2d predicted;
    double radius;
  };
  std::vector<Unconfirmed> unconfirmed;
  for (size_t k = 0; k < features.keypoints.size(); ++k) {
    const Eigen::Vector2d pixel = features.keypoints[k].cast<double>();
    const double depth = source.depth.DepthAt(pixel, options.max_relative_depth_spread);
    if (depth <= 0) continue;
    const Eigen::Vector2d ray = camera.CamFromImg(pixel);
    const Eigen::Vector3d point_in_i(ray.x() * depth, ray.y() * depth, depth);
    const Eigen::Vector3d point_in_j = cam_j_from_cam_i * point_in_i;
    if (!(point_in_j.z() > 0.1)) continue;
    const Eigen::Vector2d predicted = camera.ImgFromCam(point_in_j.hnormalized());
    if (!predicted.allFinite() || predicted.x() < 0 || predicted.y() < 0 ||
        predicted.x() >= width || predicted.y() >= height) {
      continue;
    }
    const double target_depth = target.depth.NearestAt(predicted);
    if (target_depth > 0 &&
        target_depth < point_in_j.z() * (1 - options.occlusion_margin) - 0.05) {
      continue;  // hidden behind what station j's scan sees there
    }
    const double radius = std::min(
        options.max_radius_px,
        options.base_radius_px + focal * motion_uncertainty / point_in_j.z());
    const uint8_t* descriptor = &features.descriptors[k * 128];
    const double angle = target.features.NearestDescriptorAngle(predicted, radius, descriptor,
                                                                features.inverse_norms[k]);
    const bool confirmed = angle < options.max_descriptor_angle;
    const bool repeated = !features.repeated.empty() && features.repeated[k];
    if (repeated) {
      ++counts->repeated_covisible;
      counts->repeated_confirmed += confirmed ? 1 : 0;
      continue;
    }
    ++counts->distinct_covisible;
    const int cx = std::clamp(static_cast<int>(pixel.x() / width * options.cells_x), 0,
                              options.cells_x - 1);
    const int cy = std::clamp(static_cast<int>(pixel.y() / height * options.cells_y), 0,
                              options.cells_y - 1);
    const size_t cell = static_cast<size_t>(cy * options.cells_x + cx);
    ++counts->cell_covisible[cell];
    counts->cell_confirmed[cell] += confirmed ? 1 : 0;
    if (confirmed) {
      ++counts->distinct_confirmed;
    } else {
      unconfirmed.push_back({k, predicted, radius});
    }
  }
  // Unconfirmed distinctive keypoints found elsewhere in the target image:
  // the view is there, but not where the motion puts it. An even sample.
  // All searches at once: the cosines of the sample against every target
  // keypoint as one product of unit descriptors.
  const size_t num_searches =
      std::min(unconfirmed.size(), static_cast<size_t>(options.max_conflict_searches));
  const ImageFeatures& other = target.features;
  if (num_searches == 0 || other.keypoints.empty()) return;
  const Eigen::Index num_targets = static_cast<Eigen::Index>(other.keypoints.size());
  std::vector<const Unconfirmed*> sample(num_searches);
  std::vector<size_t> sample_keypoints(num_searches);
  for (size_t s = 0; s < num_searches; ++s) {
    sample[s] = &unconfirmed[s * unconfirmed.size() / num_searches];
    sample_keypoints[s] = sample[s]->keypoint;
  }
  const Eigen::MatrixXf sample_unit = UnitDescriptors(features, &sample_keypoints);
  const Eigen::MatrixXf target_unit = UnitDescriptors(other, nullptr);
  Eigen::MatrixXf cosines(sample_unit.cols(), target_unit.cols());
  DescriptorCosines(sample_unit.data(), sample_unit.cols(), target_unit.data(),
                    target_unit.cols(), cosines.data());
  const float min_cos = static_cast<float>(std::cos(options.max_descriptor_angle));
  for (size_t s = 0; s < num_searches; ++s) {
    ++counts->distinct_searched;
    const double radius_sq = sample[s]->radius * sample[s]->radius;
    for (Eigen::Index t = 0; t < num_targets; ++t) {
      if (cosines(static_cast<Eigen::Index>(s), t) <= min_cos) continue;
      if ((other.keypoints[static_cast<size_t>(t)].cast<double>() - sample[s]->predicted)
              .squaredNorm() <= radius_sq) {
        continue;
      }
      ++counts->distinct_conflicting;
      break;
    }
  }
}

}  // namespace

ImageConsistency CheckImageConsistency(const StationImageEvidence& evidence, int station_i,
                                       int station_j, const Rigid3d& left_j_from_left_i,
                                       const ImageConsistencyOptions& options) {
  ImageConsistency result;
  const size_t n = evidence.stations.size();
  if (station_i < 0 || station_j < 0 || static_cast<size_t>(station_i) >= n ||
      static_cast<size_t>(station_j) >= n) {
    throw std::invalid_argument("image check: station index outside the evidence");
  }
  if (evidence.descriptors_released) {
    throw std::logic_error("image check: the evidence's descriptors are released (ReloadDescriptors)");
  }
  const auto& views_i = evidence.stations[static_cast<size_t>(station_i)];
  const auto& views_j = evidence.stations[static_cast<size_t>(station_j)];
  const std::array<Rigid3d, 2> cam_from_rig = {Rigid3d(), evidence.rig.right_from_left};
  const std::array<const Camera*, 2> cameras = {&evidence.rig.left, &evidence.rig.right};
  std::vector<Counts> all;
  for (int c : {kLeftCamera, kRightCamera}) {
    const Rigid3d cam_j_from_cam_i = cam_from_rig[c] * left_j_from_left_i * cam_from_rig[c].Inverse();
    const auto& vi = views_i[c];
    const auto& vj = views_j[c];
    if (!vi.usable || !vj.usable) continue;
    Counts forward, backward;
    CountOneWay(vi, vj, *cameras[c], cam_j_from_cam_i, options, &forward);
    CountOneWay(vj, vi, *cameras[c], cam_j_from_cam_i.Inverse(), options, &backward);
    all.push_back(std::move(forward));
    all.push_back(std::move(backward));
  }
  for (const Counts& counts : all) {
    result.num_distinct_covisible += counts.distinct_covisible;
    result.num_distinct_confirmed += counts.distinct_confirmed;
    result.num_distinct_searched += counts.distinct_searched;
    result.num_distinct_conflicting += counts.distinct_conflicting;
    result.num_repeated_covisible += counts.repeated_covisible;
    result.num_repeated_confirmed += counts.repeated_confirmed;
  }
  if (result.num_distinct_covisible < static_cast<size_t>(options.min_covisible)) return result;
  result.checked = true;
  result.distinct_rate = static_cast<double>(result.num_distinct_confirmed) /
                         static_cast<double>(result.num_distinct_covisible);
  if (result.num_repeated_covisible > 0) {
    result.repeated_rate = static_cast<double>(result.num_repeated_confirmed) /
                           static_cast<double>(result.num_repeated_covisible);
  }
  if (result.num_distinct_searched > 0) {
    result.conflict_rate = static_cast<double>(result.num_distinct_conflicting) /
                           static_cast<double>(result.num_distinct_searched);
  }
  // Cells where the pair's rate leads to expect a few confirmations, and
  // those of them with far fewer: dead.
  for (const Counts& counts : all) {
    for (size_t cell = 0; cell < counts.cell_covisible.size(); ++cell) {
      const double expected = counts.cell_covisible[cell] * result.distinct_rate;
      if (expected < options.min_expected_per_cell) continue;
      ++result.num_cells;
      if (counts.cell_confirmed[cell] < options.dead_cell_rate * expected) ++result.num_dead_cells;
    }
  }
  if (result.num_cells > 0) {
    result.dead_cell_fraction =
        static_cast<double>(result.num_dead_cells) / static_cast<double>(result.num_cells);
  }
  // The conflicts among all unconfirmed distinctive keypoints, from the sample.
  const double unconfirmed =
      static_cast<double>(result.num_distinct_covisible - result.num_distinct_confirmed);
  const double conflicts = result.conflict_rate * unconfirmed;
  if (result.num_distinct_conflicting >= static_cast<size_t>(options.min_conflicts) &&
      result.conflict_rate >= options.min_conflict_rate &&
      conflicts > options.max_conflict_ratio * static_cast<double>(result.num_distinct_confirmed)) {
    result.reason = "conflicts";
  } else if (result.distinct_rate < options.min_distinct_rate) {
    result.reason = "unconfirmed";
  } else if (result.num_cells >= options.min_cells &&
             result.dead_cell_fraction > options.max_dead_cell_fraction) {
    result.reason = "concentrated";
  } else if (result.num_repeated_covisible >=
             static_cast<size_t>(options.min_repeated_covisible)) {
    const bool dominated =
        static_cast<double>(result.num_repeated_covisible) >=
        options.min_repeated_share *
            static_cast<double>(result.num_repeated_covisible + result.num_distinct_covisible);
    const double min_ratio = dominated ? std::max(options.min_distinct_to_repeated,
                                                  options.min_distinct_to_repeated_any_share)
                                       : options.min_distinct_to_repeated_any_share;
    if (result.distinct_rate < min_ratio * result.repeated_rate) result.reason = "only_repeated";
  }
  result.valid = result.reason.empty();
  return result;
}

}  // namespace colmap_lidar
