#include "sfm/relative_motions.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <ostream>
#include <stdexcept>
#include <tuple>

#include "base/csv.h"
#include "base/parallel.h"
#include "stereo_rig/station_tracks.h"

namespace colmap_lidar {
namespace {

// Verified inlier matches by image pair, read once so that the workers need
// no database connection.
class GeometryCache {
 public:
  explicit GeometryCache(const std::vector<TwoViewGeometryRow>& rows) {
    for (const TwoViewGeometryRow& row : rows) rows_.emplace(row.pair_id, row.geometry);
  }
  // Columns in the order asked, as Database::ReadTwoViewGeometry gives them.
  std::optional<TwoViewGeometry> Get(uint32_t image_id1, uint32_t image_id2) const {
    const auto it = rows_.find(ImagePairToPairId(image_id1, image_id2));
    if (it == rows_.end()) return std::nullopt;
    TwoViewGeometry geometry;
    geometry.config = it->second.config;
    geometry.inlier_matches = it->second.inlier_matches;
    if (image_id1 > image_id2) {
      for (FeatureMatch& m : geometry.inlier_matches) std::swap(m.point2D_idx1, m.point2D_idx2);
    }
    return geometry;
  }

 private:
  std::map<uint64_t, TwoViewGeometry> rows_;
};

Camera CameraOf(const RigCameraConfig& config, const std::map<uint32_t, Camera>& db_cameras,
                const std::optional<uint32_t>& db_camera_id) {
  if (config.camera_model_id && !config.camera_params.empty()) {
    Camera camera;
    camera.model_id = *config.camera_model_id;
    camera.params = config.camera_params;
    if (db_camera_id && db_cameras.count(*db_camera_id)) {
      camera.width = db_cameras.at(*db_camera_id).width;
      camera.height = db_cameras.at(*db_camera_id).height;
    }
    return camera;
  }
  if (!db_camera_id || db_cameras.count(*db_camera_id) == 0) {
    throw std::runtime_error("rig camera '" + config.image_prefix +
                             "' gives no intrinsics and no database image of it was found");
  }
  return db_cameras.at(*db_camera_id);
}

}  // namespace

bool RelativeMotionsOptions::Check(std::string* error) const {
  if (!motion.Check(error)) return false;
  if (min_num_matches < 1) {
    if (error) *error = "min_num_matches must be at least 1";
    return false;
  }
  return true;
}

StereoRig StereoRigFromConfig(const RigConfig& rig, const Database& db,
                              const StationSet& stations) {
  if (rig.cameras.size() != 2) {
    throw std::runtime_error("a stereo rig has 2 cameras, the config has " +
                             std::to_string(rig.cameras.size()));
  }
  std::map<uint32_t, Camera> db_cameras;
  for (const Camera& camera : db.ReadAllCameras()) db_cameras[camera.camera_id] = camera;
  std::map<uint32_t, uint32_t> camera_of_image;
  for (const DatabaseImage& image : db.ReadAllImages()) camera_of_image[image.image_id] = image.camera_id;
  std::optional<uint32_t> left_camera, right_camera;
  for (const Station& s : stations.stations) {
    if (!left_camera && s.left_image_id) left_camera = camera_of_image.at(*s.left_image_id);
    if (!right_camera && s.right_image_id) right_camera = camera_of_image.at(*s.right_image_id);
  }
  const RigCameraConfig& ref = rig.RefCamera();
  const RigCameraConfig& other = &rig.cameras[0] == &ref ? rig.cameras[1] : rig.cameras[0];
  StereoRig stereo;
  stereo.left = CameraOf(ref, db_cameras, left_camera);
  stereo.right = CameraOf(other, db_cameras, right_camera);
  stereo.right_from_left = other.cam_from_rig;
  return stereo;
}

RelativeMotionsResult SolveRelativeMotions(const Database& db, const StationSet& stations,
                                           const StereoRig& rig,
                                           const RelativeMotionsOptions& options,
                                           std::ostream* log) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  const auto start = std::chrono::steady_clock::now();
  // One read of the two-view geometries serves the candidates and the cache.
  const std::vector<TwoViewGeometryRow> rows = db.ReadAllTwoViewGeometries();
  const std::vector<StationPairCandidate> candidates =
      CandidateStationPairs(rows, stations, options.min_num_matches);
  const GeometryCache geometries(rows);
  // Keypoints of every station image, read once.
  std::map<uint32_t, std::vector<Keypoint>> keypoints;
  for (const Station& s : stations.stations) {
    for (const auto& id : {s.left_image_id, s.right_image_id}) {
      if (id) keypoints[*id] = db.ReadKeypoints(*id);
    }
  }
  // Every inlier match of the station images names a keypoint the image has
  // (else a missing keypoints row surfaced as a bare vector::_M_range_check
  // from a worker thread; issue 14, class 7).
  for (const TwoViewGeometryRow& row : rows) {
    const auto k1 = keypoints.find(row.image_id1), k2 = keypoints.find(row.image_id2);
    if (k1 == keypoints.end() || k2 == keypoints.end()) continue;
    for (const FeatureMatch& m : row.geometry.inlier_matches) {
      for (const auto& [idx, image_keypoints, image_id] :
           {std::tuple{m.point2D_idx1, &k1->second, row.image_id1},
            std::tuple{m.point2D_idx2, &k2->second, row.image_id2}}) {
        if (idx < image_keypoints->size()) continue;
        throw std::runtime_error(
            db.path() + ": two_view_geometries: pair_id " + std::to_string(row.pair_id) +
            ": a match refers to keypoint " + std::to_string(idx) + " of image_id " +
            std::to_string(image_id) + ", which has " + std::to_string(image_keypoints->size()) +
            (image_keypoints->empty() ? " (no keypoints row)" : " keypoints"));
      }
    }
  }
  if (log) {
    *log << "[relative_motions] " << candidates.size() << " candidate station pairs of "
         << stations.stations.size() << " stations (at least " << options.min_num_matches
         << " verified matches)\n";
  }

  std::vector<StationPairMotion> results(candidates.size());
  std::atomic<size_t> done{0};
  std::mutex log_mutex;
  ParallelFor(candidates.size(), options.num_threads, [&](size_t c) {
    const Station& a = stations.stations[static_cast<size_t>(candidates[c].station_a)];
    const Station& b = stations.stations[static_cast<size_t>(candidates[c].station_b)];
    const std::array<std::optional<uint32_t>, kNumStationViews> image_ids = {
        a.left_image_id, a.right_image_id, b.left_image_id, b.right_image_id};
    const StationPairTracks tracks = BuildStationPairTracks(
        image_ids, [&](uint32_t id1, uint32_t id2) { return geometries.Get(id1, id2); });
    std::vector<StationCorrespondence> correspondences;
    correspondences.reserve(tracks.tracks.size());
    for (const StationTrack& track : tracks.tracks) {
      StationCorrespondence correspondence;
      for (int v = 0; v < kNumStationViews; ++v) {
        if (!track.point2D_idx[v]) continue;
        const Keypoint& k = keypoints.at(*image_ids[v])[*track.point2D_idx[v]];  // checked above
        correspondence.pixels[v] = Eigen::Vector2d(k.x, k.y);
      }
      correspondences.push_back(correspondence);
    }
    RelativeMotionOptions motion_options = options.motion;
    // Reproducible whatever the threads: the seed depends on the pair.
    motion_options.random_seed = options.motion.random_seed * 1000003u + c;
    StationPairMotion& result = results[c];
    result.station_i = candidates[c].station_a;
    result.station_j = candidates[c].station_b;
    result.motion =
        options.four_view_only
            ? EstimateRelativeMotion(rig, ViewType::kFourView, correspondences, motion_options)
            : EstimateRelativeMotionBestType(rig, correspondences, motion_options);
    const size_t finished = ++done;
    if (log) {
      std::lock_guard<std::mutex> lock(log_mutex);
      if (!result.motion.success) {
        *log << "[relative_motions] " << a.name << "-" << b.name
             << ": failed: " << result.motion.failure_reason << "\n";
      }
      if (finished == candidates.size() || finished % std::max<size_t>(1, candidates.size() / 10) == 0) {
        *log << "[relative_motions] " << finished << "/" << candidates.size()
             << " station pairs (" << std::fixed << std::setprecision(1)
             << std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()
             << " s)\n";
      }
    }
  });

  RelativeMotionsResult out;
  out.num_candidates = static_cast<int>(candidates.size());
  for (StationPairMotion& r : results) {
    (r.motion.success ? out.solved : out.failed).push_back(std::move(r));
  }
  return out;
}

namespace {
const char* const kRelativeMotionsHeader =
    "station_i,station_j,view_type,num_correspondences,num_inliers,qw,qx,qy,qz,tx,ty,tz";
}  // namespace

void WriteRelativeMotionsCsv(const std::string& path, const StationSet& stations,
                             const std::vector<StationPairMotion>& motions) {
  std::vector<std::vector<std::string>> rows;
  for (const StationPairMotion& m : motions) {
    std::vector<std::string> row = {stations.stations[static_cast<size_t>(m.station_i)].name,
                                    stations.stations[static_cast<size_t>(m.station_j)].name,
                                    ViewTypeName(m.motion.view_type),
                                    std::to_string(m.motion.num_correspondences),
                                    std::to_string(m.motion.num_inliers)};
    const Vector7d p = m.motion.left_j_from_left_i.ToParams();
    for (int k = 0; k < 7; ++k) row.push_back(CsvField("%.17g", p[k]));
    rows.push_back(std::move(row));
  }
  WriteCsvTable(path, "relative-motion table", kRelativeMotionsHeader, rows);
}

void CheckRelativeMotionsCsvReplaceable(const std::string& path) {
  CheckCsvTableReplaceable(path, "relative-motion table", kRelativeMotionsHeader);
}

std::vector<RelativeMotionRecord> ReadRelativeMotionsCsv(const std::string& path) {
  std::vector<RelativeMotionRecord> records;
  std::set<std::pair<std::string, std::string>> seen;
  for (const CsvRow& row : ReadCsvTable(path, kRelativeMotionsHeader, "relative-motion table")) {
    const std::string where = path + ":" + std::to_string(row.line_number) + ": ";
    const std::vector<std::string>& fields = row.fields;
    auto number = [&](size_t k) { return CsvNumber(path, row, k); };
    RelativeMotionRecord r;
    r.station_i = fields[0];
    r.station_j = fields[1];
    r.view_type = fields[2];
    if (r.station_i.empty() || r.station_j.empty()) throw std::runtime_error(where + "empty station name");
    if (r.station_i == r.station_j) {
      throw std::runtime_error(where + "station " + r.station_i + " is paired with itself");
    }
    if (!seen.insert(std::minmax(r.station_i, r.station_j)).second) {
      throw std::runtime_error(where + "pair " + r.station_i + "-" + r.station_j +
                               " is listed twice");
    }
    // Counts: whole numbers an int holds (a cast of 3e10 is undefined).
    auto count = [&](size_t k) {
      const double value = number(k);
      if (!(value >= 0 && value <= std::numeric_limits<int>::max()) || value != std::floor(value)) {
        throw std::runtime_error(where + "field " + std::to_string(k + 1) + " '" + fields[k] +
                                 "' is not a count (a whole number from 0 to " +
                                 std::to_string(std::numeric_limits<int>::max()) + ")");
      }
      return static_cast<int>(value);
    };
    r.num_correspondences = count(3);
    r.num_inliers = count(4);
    if (r.num_inliers > r.num_correspondences) {
      throw std::runtime_error(where + std::to_string(r.num_inliers) + " inliers of " +
                               std::to_string(r.num_correspondences) + " correspondences");
    }
    Eigen::Quaterniond q(number(5), number(6), number(7), number(8));
    if (std::abs(q.norm() - 1) > 0.01) {
      throw std::runtime_error(where + "quaternion of norm " + std::to_string(q.norm()) +
                               " is not a rotation");
    }
    q.normalize();
    r.left_j_from_left_i = Rigid3d(q, Eigen::Vector3d(number(9), number(10), number(11)));
    records.push_back(std::move(r));
  }
  return records;
}

}  // namespace colmap_lidar
