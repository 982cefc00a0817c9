#include "sfm/lidar_mapper.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <ostream>
#include <set>
#include <unordered_map>
#include <unordered_set>

#include <nlohmann/json.hpp>

#include "base/atomic_file.h"
#include "base/parallel.h"
#include "base/recording_stream.h"
#include "lidar/cell_key.h"
#include "lidar/scan_io.h"
#include "colmap_ext/rig_config.h"
#include "sfm/cloud_colors.h"
#include "stereo_rig/stations.h"

namespace colmap_lidar {

bool LidarMapperOptions::Check(std::string* error) const {
  if (!motions.Check(error) || !validation.Check(error) || !pose_graph.Check(error) ||
      !triangulation.Check(error) || !refinement.Check(error) || !planes.Check(error)) {
    return false;
  }
  if (!(cloud_voxel_size >= 0)) {
    if (error) *error = "cloud_voxel_size must not be negative";
    return false;
  }
  if (min_component_stations < 2) {
    if (error) *error = "min_component_stations must be at least 2";
    return false;
  }
  if (!(warm_start_max_rotation_deg >= 0 && warm_start_max_translation_m >= 0)) {
    if (error) *error = "warm_start_max_rotation_deg and _translation_m must not be negative";
    return false;
  }
  return true;
}

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using Json = nlohmann::ordered_json;

// A validated station pair for report.json: the stations, what rejected it
// (empty when valid) and each check's numbers (null where it did not run).
Json PairValidationToJson(const PairValidation& v, const StationSet& stations) {
  auto number = [](bool computed, double value) { return computed ? Json(value) : Json(); };
  return {{"station_i", stations.stations[static_cast<size_t>(v.station_i)].name},
          {"station_j", stations.stations[static_cast<size_t>(v.station_j)].name},
          {"by", v.RejectedBy()},
          {"rc_ij", number(v.grid_checked, v.rc_ij.ratio)},
          {"rc_ji", number(v.grid_checked, v.rc_ji.ratio)},
          {"image_distinct_rate", number(v.image.checked, v.image.distinct_rate)},
          {"image_repeated_rate", number(v.image.checked, v.image.repeated_rate)},
          {"image_conflict_rate", number(v.image.checked, v.image.conflict_rate)},
          {"image_reason", v.image.reason},
          {"success_rate", number(v.cycle_checked, v.cycle.success_rate)},
          {"decided_by", v.DecidedBy()},
          {"backbone_path", [&] {
             Json path = Json::array();
             for (int s : v.backbone_path) path.push_back(stations.stations[static_cast<size_t>(s)].name);
             return path;
           }()},
          {"backbone_mahalanobis_sq", number(v.backbone.tested, v.backbone.mahalanobis_sq)},
          {"backbone_unconstrained", v.backbone.unconstrained}};
}

// The LiDAR backbone for report.json: its frames, variance factor and every
// LiDAR-only motion (lidar_j_from_lidar_i, w first) with its standard
// deviations (after the variance factor).
Json BackboneToJson(const LidarBackbone& backbone, const StationSet& stations) {
  auto name = [&](int s) { return stations.stations[static_cast<size_t>(s)].name; };
  Json edges = Json::array();
  for (const BackboneEdge& e : backbone.edges) {
    const Vector7d params = e.lidar_j_from_lidar_i.ToParams();
    const Vector6d sigma = e.covariance.diagonal().cwiseSqrt();
    edges.push_back({{"station_i", name(e.station_i)},
                     {"station_j", name(e.station_j)},
                     {"chain", e.chain},
                     {"ambiguous", e.ambiguous},
                     {"lidar_j_from_lidar_i", std::vector<double>(params.data(), params.data() + 7)},
                     {"sigma_translation_m", {sigma(0), sigma(1), sigma(2)}},
                     {"sigma_rotation_deg",
                      {sigma(3) * 180 / M_PI, sigma(4) * 180 / M_PI, sigma(5) * 180 / M_PI}},
                     {"inlier_fraction", e.inlier_fraction}});
  }
  Json frames = Json::object();
  for (size_t s = 0; s < backbone.frame.size(); ++s) frames[name(static_cast<int>(s))] = backbone.frame[s];
  return {{"variance_factor", backbone.variance_factor},
          {"num_closures", backbone.num_closures},
          {"num_direct_beyond_reach", backbone.num_direct_beyond_reach},
          {"num_direct_from_image_odometry", backbone.num_direct_from_image_odometry},
          {"num_direct_failed", backbone.num_direct_failed},
          {"num_direct_ambiguous", backbone.num_direct_ambiguous},
          {"num_direct_contradicted", backbone.num_direct_contradicted},
          {"frame_of_station", frames},
          {"edges", edges},
          {"warnings", backbone.warnings}};
}

// The scans of `stations` merged into the world frame of the component,
// one point per voxel of side `voxel` (the first to land in it).
PointCloud MergeScans(const std::vector<int>& stations, const StationSet& set,
                      const std::vector<Rigid3d>& rig_from_world, const Rigid3d& lidar_from_rig,
                      double voxel, std::ostream& err) {
  PointCloud merged;
  std::unordered_set<CellKey, CellKeyHash> taken;
  bool every_scan_has_intensity = true;
  for (int s : stations) {
    const Station& station = set.stations[static_cast<size_t>(s)];
    if (!station.has_scan()) continue;
    PointCloud scan;
    try {
      scan = ReadScan(station.lidar_path);
    } catch (const std::exception& e) {
      err << "warning: " << e.what() << "; not in the merged cloud\n";
      continue;
    }
    every_scan_has_intensity = every_scan_has_intensity && !scan.intensities.empty();
    const Rigid3d world_from_lidar =
        (lidar_from_rig * rig_from_world[static_cast<size_t>(s)]).Inverse();
    for (size_t k = 0; k < scan.points.size(); ++k) {
      const Eigen::Vector3d p = world_from_lidar * scan.points[k];
      if (voxel > 0) {
        // A point whose voxel has no key (beyond int32 cells) stays out.
        const std::optional<CellKey> key = CellKeyOf(p, voxel);
        if (!key || !taken.insert(*key).second) continue;
      }
      merged.points.push_back(p);
      if (every_scan_has_intensity) merged.intensities.push_back(scan.intensities[k]);
    }
  }
  // Scans with and without intensity: none in the merged cloud.
  if (!every_scan_has_intensity) merged.intensities.clear();
  return merged;
}

// rig.json's extrinsic and how well it is known: its sigma or covariance,
// or ExtrinsicPrior's default.
ExtrinsicPrior ExtrinsicPriorOf(const RigConfig& rig) {
  ExtrinsicPrior prior;
  prior.lidar_from_rig = rig.lidar_from_rig.value_or(Rigid3d());
  if (rig.lidar_from_rig_sigma) {
    prior.sigma_rotation_deg = (*rig.lidar_from_rig_sigma)[0];
    prior.sigma_translation_m = (*rig.lidar_from_rig_sigma)[1];
  }
  if (rig.lidar_from_rig_covariance) {
    Matrix6d covariance;
    for (int i = 0; i < 36; ++i) covariance(i / 6, i % 6) = (*rig.lidar_from_rig_covariance)[i];
    prior.covariance = covariance;
  }
  return prior;
}

// One model's images (views) and points, as triangulation made them and the
// bundle adjustment refines them.
struct ModelPoints {
  std::vector<uint32_t> image_ids;
  std::map<uint32_t, size_t> view_of_image;
  std::vector<TriangulationView> views;
  std::vector<std::vector<TrackElement>> tracks;
  std::vector<std::optional<TriangulatedTrack>> points;
};

// The scans' plane patches for the joint adjustment: a model's are read and
// indexed for each round's association and freed before its solve (the
// solver's memory and theirs are then never needed at once; reading them
// again costs about 2 s a round per 100 stations, some 10% of the
// adjustment: docs/BENCHMARKS.md, fourth round). A scan that cannot be read
// is warned about once and leaves its station without LiDAR residuals.
class ScanPlanesCache {
 public:
  ScanPlanesCache(const StationSet& stations, const ScanPlanesOptions& options)
      : stations_(stations),
        options_(options),
        planes_(stations.stations.size()),
        failed_(stations.stations.size(), 0) {}

  // By station index: the planes of the `wanted` stations that have a usable
  // scan, null for every other station. Reads the missing ones in parallel.
  std::vector<const ScanPlanes*> For(const std::vector<int>& wanted, int num_threads,
                                     std::ostream& err) {
    std::mutex err_mutex;
    ParallelFor(wanted.size(), num_threads, [&](size_t k) {
      const size_t s = static_cast<size_t>(wanted[k]);
      const Station& station = stations_.stations[s];
      if (planes_[s] || failed_[s] || !station.has_scan()) return;
      try {
        planes_[s] = std::make_unique<ScanPlanes>(ReadScan(station.lidar_path).points, options_);
      } catch (const std::exception& e) {
        failed_[s] = 1;
        std::lock_guard<std::mutex> lock(err_mutex);
        err << "warning: " << e.what() << "; the station has no LiDAR residuals\n";
      }
    });
    std::vector<const ScanPlanes*> result(planes_.size(), nullptr);
    for (int s : wanted) result[static_cast<size_t>(s)] = planes_[static_cast<size_t>(s)].get();
    return result;
  }

  // Frees every scan's planes (For reads them again).
  void Release() {
    for (std::unique_ptr<ScanPlanes>& planes : planes_) planes.reset();
  }

 private:
  const StationSet& stations_;
  ScanPlanesOptions options_;
  std::vector<std::unique_ptr<ScanPlanes>> planes_;
  std::vector<char> failed_;  // char, not bool: written from several threads
};

// One model's scans from the cache, for RefineJointly.
class ModelScanPlanes : public ScanPlanesSource {
 public:
  ModelScanPlanes(ScanPlanesCache* cache, const std::vector<int>& stations, int num_threads,
                  std::ostream& err)
      : cache_(cache), stations_(stations), num_threads_(num_threads), err_(err) {}
  std::vector<const ScanPlanes*> Acquire() override {
    return cache_->For(stations_, num_threads_, err_);
  }
  void Release() override { cache_->Release(); }

 private:
  ScanPlanesCache* cache_;
  const std::vector<int>& stations_;
  int num_threads_;
  std::ostream& err_;
};

// The residuals' counts, RMS and median; with their histograms when asked
// (report.html draws those before and after the adjustment).
Json StatsJson(const JointBundleStats& stats, bool with_histograms = false) {
  auto one = [with_histograms](const ResidualStats& r) {
    Json json{{"count", r.count}, {"rms", r.rms}, {"median", r.median}};
    if (with_histograms) {
      json["histogram"] = {{"edges", r.histogram_edges}, {"counts", r.histogram_counts}};
    }
    return json;
  };
  return {{"camera_px", one(stats.camera)}, {"lidar_m", one(stats.lidar)},
          {"joint_m", one(stats.joint)}};
}

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Logs a stage's start ("[n/6] name") and, from Done(), its summary and time.
class StageLog {
 public:
  StageLog(std::ostream& out, int number, std::string name)
      : out_(out), name_(std::move(name)), start_(Clock::now()) {
    out_ << "[" << number << "/6] " << name_ << "\n" << std::flush;
  }
  // Logs `summary` with the stage's time; returns the time, in seconds.
  double Done(const std::string& summary) {
    const double seconds = SecondsSince(start_);
    out_ << "      " << summary << " (" << std::fixed;
    out_.precision(1);
    out_ << seconds << " s)\n" << std::flush;
    out_.unsetf(std::ios::fixed);
    return seconds;
  }
  const std::string& name() const { return name_; }

 private:
  std::ostream& out_;
  std::string name_;
  Clock::time_point start_;
};

// A stage's name in the log and report.json, and its time.
struct StageTime {
  std::string name;
  double seconds = 0;
};

// How many motions each check rejected.
struct RejectionCounts {
  size_t backbone = 0, grid = 0, image = 0, cycle = 0, valid = 0;
  size_t backbone_confirmed = 0, backbone_undecided = 0;  // tested, not rejected by it
};

RejectionCounts CountRejections(const std::vector<PairValidation>& validations) {
  RejectionCounts counts;
  for (const PairValidation& v : validations) {
    const std::string by = v.RejectedBy();
    counts.backbone += by == "backbone" ? 1 : 0;
    counts.backbone_confirmed += v.backbone.confirms ? 1 : 0;
    counts.backbone_undecided += v.backbone.tested && !v.backbone.Decides() ? 1 : 0;
    counts.grid += by == "grid" ? 1 : 0;
    counts.image += by == "image" ? 1 : 0;
    counts.cycle += by == "cycle" ? 1 : 0;
    counts.valid += v.valid ? 1 : 0;
  }
  return counts;
}

// Stage 5's outcome for one model.
struct ModelAdjustment {
  size_t num_stations = 0;
  size_t num_points = 0;
  JointRefinementResult refinement;
  Rigid3d lidar_from_rig_before, lidar_from_rig_after;
  Rigid3d right_from_left_before, right_from_left_after;
};

// Stages 2 to 5 of one pass (the second one with the refined extrinsic).
struct MapperPass {
  std::vector<PairValidation> validations;      // 2, one per solved motion
  std::vector<PoseGraphEdge> graph_edges;       // 3, the valid motions
  std::vector<PoseGraphComponent> models;       // 3, the parts large enough
  std::vector<std::string> stations_in_no_model;
  std::vector<ModelPoints> points;              // 4, per model
  size_t num_tracks = 0, num_points = 0;
  std::vector<ModelAdjustment> adjustments;     // 5, per model when it ran
  std::vector<Rigid3d> lidar_from_rig;          // per model, after stage 5
  std::vector<Rigid3d> right_from_left;
  StageTime validation_time, poses_time, triangulation_time, adjustment_time;
};

// Stage 6's outcome for one model: what was written and its checks.
struct WrittenModel {
  std::string path;
  // Each station of the model (name order) and where its rig is: the centre
  // of its left camera (of its right one when only that image is in).
  struct StationCenter {
    std::string name, image_name;  // the image whose centre it is
    Eigen::Vector3d center;
  };
  std::vector<StationCenter> station_centers;
  size_t num_images = 0, num_points3D = 0, num_observations = 0, num_lidar_points = 0;
  size_t num_lidar_points_seen = 0;  // coloured from an image
  bool cloud_colored = false;
  double mean_reprojection_error_px = 0;
  std::vector<PairValidation> lidar_contradictions;
  size_t num_scan_pairs_checked = 0;
  size_t num_image_pairs_checked = 0, num_image_contradicting = 0;
};

// The pipeline of the paper's Fig. 2, one method per stage. The stages keep
// their results; the report is assembled from them once they have run.
class LidarMapper {
 public:
  LidarMapper(const LidarMapperPaths& paths, const LidarMapperOptions& options, std::ostream& out,
              std::ostream& err)
      : paths_(paths), options_(options), out_(out), err_(err, "warning: ") {}

  int Run() {
    try {
      std::string error;
      if (!options_.Check(&error) || !paths_.Check(&error)) {
        err_ << "error: " << error << "\n";
        return 2;
      }
      if (!CheckOutputFolder(paths_.output_path, &error)) {
        err_ << "error: " << error << "\n";
        return 1;
      }
      start_ = Clock::now();
      SolveRelativeMotionsOfStations();  // 1
      // Stages 2 to 5; once more when the bundle adjustment moved the
      // extrinsic noticeably: the grid check depends on it (a 2 degree error
      // moves a cell 10 m away by 35 cm), and the first pass may have
      // rejected correct motions with it.
      for (int pass = 0; pass < NumPasses(); ++pass) {
        if (pass == 1 && !ExtrinsicMovedEnough()) break;
        passes_.emplace_back();
        ValidateMotions(pass);                     // 2
        if (pass == 1 && KeptFirstPassOnSameVerdicts()) break;
        if (!ComputeGlobalPoses(pass)) return 1;   // 3
        if (pass == 1 && KeptFirstPassOnSameModels()) break;
        TriangulateTracks(pass);                   // 4
        AdjustJointly(pass);                       // 5
      }
      WriteModels();  // 6
      WriteReport();
      return 0;
    } catch (const std::exception& e) {
      err_ << "error: " << e.what() << "\n";
      return 1;
    }
  }

 private:
  const MapperPass& last() const { return passes_.back(); }
  MapperPass& last() { return passes_.back(); }
  const std::string& StationName(int s) const {
    return stations_.stations[static_cast<size_t>(s)].name;
  }

  // 1. The rig, the database's images grouped into stations, and the
  // relative motion of every candidate station pair.
  void SolveRelativeMotionsOfStations() {
    StageLog log(out_, 1, "stations and relative motions");
    rig_ = ReadRigConfig(paths_.rig_config_path);
    db_.emplace(Database::Open(paths_.database_path, Database::Mode::kReadOnly));
    const std::vector<DatabaseImage> images = db_->ReadAllImages();
    for (const DatabaseImage& image : images) image_by_id_[image.image_id] = image;
    stations_ = GroupImagesIntoStations(images, rig_, paths_.lidar_path);
    LogStationWarnings(stations_, paths_.rig_config_path, err_);
    stereo_ = StereoRigFromConfig(rig_, *db_, stations_);
    RelativeMotionsOptions motion_options = options_.motions;
    motion_options.num_threads = options_.num_threads;
    motions_ = SolveRelativeMotions(*db_, stations_, stereo_, motion_options, &err_);
    for (const StationPairMotion& m : motions_.solved) {
      edges_.push_back({m.station_i, m.station_j, m.motion.left_j_from_left_i, 0,
                        m.motion.covariance});
    }
    rows_ = db_->ReadAllTwoViewGeometries();
    scan_planes_ = std::make_unique<ScanPlanesCache>(stations_, options_.planes);
    for (const Station& s : stations_.stations) num_with_scan_ += s.has_scan() ? 1 : 0;

    validation_ = options_.validation;
    validation_.num_threads = options_.num_threads;
    if (!rig_.lidar_from_rig && validation_.grid_check) {
      err_ << "warning: " << paths_.rig_config_path
           << ": no \"lidar\" extrinsic; the grid check is skipped\n";
      validation_.grid_check = false;
    }
    if (!rig_.lidar_from_rig) {
      validation_.image_check = false;  // no depth for the images
      if (validation_.backbone_check) {
        err_ << "warning: " << paths_.rig_config_path
             << ": no \"lidar\" extrinsic; the LiDAR backbone check is skipped\n";
        validation_.backbone_check = false;  // no way from the scans' frames to the rig's
      }
    }
    validation_extrinsic_ = rig_.lidar_from_rig.value_or(Rigid3d());
    const ExtrinsicPrior prior = ExtrinsicPriorOf(rig_);
    validation_.backbone.lidar_from_rig_covariance =
        prior.covariance ? LidarFromRigCovariance(validation_extrinsic_, *prior.covariance)
                         : LidarFromRigCovariance(validation_extrinsic_, prior.sigma_rotation_deg,
                                                  prior.sigma_translation_m);
    motions_time_ = {log.name(), log.Done(std::to_string(stations_.stations.size()) +
                                          " stations (" + std::to_string(num_with_scan_) +
                                          " with a scan); " +
                                          std::to_string(motions_.solved.size()) + " of " +
                                          std::to_string(motions_.num_candidates) +
                                          " candidate pairs solved")};
  }

  // Two passes where the second can differ: the grid check runs and the
  // adjustment refines the extrinsic.
  int NumPasses() const {
    return options_.revalidate && validation_.grid_check && options_.joint_bundle_adjustment &&
                   options_.refinement.bundle.refine_lidar_from_rig
               ? 2
               : 1;
  }

  // Between the passes: whether the largest model's extrinsic moved enough
  // to validate again with it (then the validation takes it).
  bool ExtrinsicMovedEnough() {
    const Rigid3d change = passes_.front().lidar_from_rig.front() * validation_extrinsic_.Inverse();
    first_pass_change_deg_ = RotationAngleDeg(change.rotation);
    first_pass_change_m_ = change.translation.norm();
    if (first_pass_change_deg_ < options_.revalidate_min_rotation_deg &&
        first_pass_change_m_ < options_.revalidate_min_translation_m) {
      return false;
    }
    out_ << "      lidar_from_rig moved by " << first_pass_change_m_ << " m and "
         << first_pass_change_deg_
         << " deg: the stages again from the validation, with the refined extrinsic\n";
    validation_extrinsic_ = passes_.front().lidar_from_rig.front();
    return true;
  }

  // After the second validation: when it keeps exactly the motions the
  // first kept, stages 3 to 5 would start from the same pose graph and end
  // at the same adjustment (the first one already refined the extrinsic);
  // the first pass's results are kept for the second instead.
  bool KeptFirstPassOnSameVerdicts() {
    const MapperPass& first = passes_.front();
    MapperPass& second = last();
    for (size_t m = 0; m < second.validations.size(); ++m) {
      if (second.validations[m].valid != first.validations[m].valid) return false;
    }
    out_ << "      the same " << CountRejections(second.validations).valid
         << " motions valid as in the first pass: its poses, points and adjustment kept\n";
    KeepFirstPass("the same motions are valid", 0);
    return true;
  }

  // Or, with other motions valid, the same models: each of the same
  // stations, its pose graph over the same station pairs (the motions valid
  // only now were left out, far from the spanning tree's poses, and none it
  // used was rejected). Triangulation and adjustment would start again from
  // the same motions.
  bool KeptFirstPassOnSameModels() {
    const MapperPass& first = passes_.front();
    MapperPass& second = last();
    auto pairs_of = [](const MapperPass& p, const PoseGraphComponent& model) {
      std::set<std::pair<int, int>> pairs;
      for (size_t e : model.edges) {
        pairs.insert({p.graph_edges[e].station_i, p.graph_edges[e].station_j});
      }
      return pairs;
    };
    if (first.adjustments.empty() || first.models.size() != second.models.size()) return false;
    for (size_t c = 0; c < first.models.size(); ++c) {
      if (first.models[c].stations != second.models[c].stations ||
          pairs_of(first, first.models[c]) != pairs_of(second, second.models[c])) {
        return false;
      }
    }
    out_ << "      the same models over the same motions as in the first pass: its poses, points "
            "and adjustment kept\n";
    KeepFirstPass("the same motions in its pose graphs", second.poses_time.seconds);
    return true;
  }

  // The first pass whole as the second, with the second validation.
  void KeepFirstPass(const std::string& why, double poses_seconds) {
    const MapperPass& first = passes_.front();
    MapperPass& second = last();
    MapperPass kept_first = first;
    kept_first.validations = std::move(second.validations);
    kept_first.validation_time = second.validation_time;
    second = std::move(kept_first);
    const std::string kept = " (kept from the first pass: " + why + ")";
    second.poses_time = {"global poses again" + kept, poses_seconds};
    second.triangulation_time = {"RANSAC triangulation again" + kept, 0};
    second.adjustment_time = {"joint bundle adjustment again" + kept, 0};
  }

  // The second pass: where the first pass's adjustment holds every station
  // of `model` in one model and agrees with this pass's pose graph at each
  // of them (within warm_start_max_rotation_deg and _translation_m, after
  // bringing the two to the same root), the model starts from the adjusted
  // poses: the same solution, nearer. A pose graph that moved any station
  // farther (a motion rejected now that the first pass relied on) keeps its
  // own poses.
  bool StartFromFirstAdjustment(PoseGraphComponent* model) const {
    const MapperPass& first = passes_.front();
    if (first.adjustments.empty()) return false;
    for (const PoseGraphComponent& adjusted : first.models) {
      if (!std::includes(adjusted.stations.begin(), adjusted.stations.end(),
                         model->stations.begin(), model->stations.end())) {
        continue;
      }
      const size_t root = static_cast<size_t>(model->root);
      // The first pass's world from this pass's: both place the root alike.
      const Rigid3d first_world_from_world =
          adjusted.rig_from_world[root].Inverse() * model->rig_from_world[root];
      std::vector<Rigid3d> warm = model->rig_from_world;
      for (int s : model->stations) {
        const size_t k = static_cast<size_t>(s);
        warm[k] = adjusted.rig_from_world[k] * first_world_from_world;
        const Rigid3d change = warm[k] * model->rig_from_world[k].Inverse();
        if (RotationAngleDeg(change.rotation) > options_.warm_start_max_rotation_deg ||
            (warm[k].Inverse().translation - model->rig_from_world[k].Inverse().translation)
                    .norm() > options_.warm_start_max_translation_m) {
          return false;
        }
      }
      model->rig_from_world = std::move(warm);
      return true;
    }
    return false;
  }

  // 2. Every solved motion through the grid, image and cycle checks. The
  // grids do not depend on the extrinsic and are built in the first pass
  // only; the image check's depth images do and are built again.
  void ValidateMotions(int pass) {
    StageLog log(out_, 2,
                 pass == 0 ? "validation (grid consistency, triplet cycles)"
                           : "validation again, with the refined lidar_from_rig");
    MapperPass& p = last();
    if (pass == 0) {
      StationPairsValidation first = ValidateStationPairsWithScans(
          stations_, edges_, validation_extrinsic_, validation_, &err_, &*db_, &stereo_);
      grids_ = std::move(first.grids);
      backbone_ = std::move(first.backbone);
      image_evidence_ = std::move(first.images);
      p.validations = std::move(first.validations);
    } else {
      if (validation_.image_check) {
        ReloadDescriptors(*db_, &image_evidence_);
        BuildDepthImages(stations_, validation_extrinsic_, validation_.image,
                         validation_.num_threads, &err_, &image_evidence_);
      }
      p.validations = ValidateStationPairs(edges_, Grids(), validation_extrinsic_, validation_,
                                           &err_,
                                           validation_.image_check ? &image_evidence_ : nullptr,
                                           validation_.backbone_check ? &backbone_ : nullptr);
    }
    const RejectionCounts counts = CountRejections(p.validations);
    p.validation_time = {log.name(),
                         log.Done(std::to_string(counts.valid) + " valid; the LiDAR backbone confirmed " +
                                  std::to_string(counts.backbone_confirmed) + ", rejected " +
                                  std::to_string(counts.backbone) + ", could not tell " +
                                  std::to_string(counts.backbone_undecided) +
                                  "; rejected by the grid check " +
                                  std::to_string(counts.grid) + ", by the image check " +
                                  std::to_string(counts.image) + ", by the cycle check " +
                                  std::to_string(counts.cycle))};
  }

  // The grids of the first validation, built again if they were released
  // (the same scans and options give the same grids; a scan that cannot be
  // read now is warned about).
  const StationGrids& Grids() {
    if (grids_released_) {
      StationGrids again = BuildStationGrids(stations_, validation_.grid,
                                             validation_.num_threads, nullptr);
      for (const std::string& warning : again.warnings) {
        if (std::find(grids_.warnings.begin(), grids_.warnings.end(), warning) ==
            grids_.warnings.end()) {
          err_ << "warning: " << warning << "\n";
        }
      }
      grids_ = std::move(again);
      grids_released_ = false;
    }
    return grids_;
  }
  void ReleaseGrids() {
    if (grids_released_ || grids_.NumUsable() == 0) return;
    for (auto& grid : grids_.grids) grid.reset();
    grids_released_ = true;
  }

  // 3. A maximum spanning tree and a pose graph per connected part of the
  // valid motions; parts of fewer than min_component_stations are dropped.
  // False (with the error) when no part is left.
  bool ComputeGlobalPoses(int pass) {
    StageLog log(out_, 3, pass == 0 ? "global poses (spanning tree, pose graph)"
                                    : "global poses again");
    MapperPass& p = last();
    for (size_t m = 0; m < motions_.solved.size(); ++m) {
      if (!p.validations[m].valid) continue;
      const StationPairMotion& motion = motions_.solved[m];
      p.graph_edges.push_back({motion.station_i, motion.station_j,
                               motion.motion.left_j_from_left_i,
                               static_cast<double>(std::max(1, motion.motion.num_correspondences))});
    }
    const int n = static_cast<int>(stations_.stations.size());
    std::set<int> placed;
    for (PoseGraphComponent& c : colmap_lidar::EstimateGlobalPoses(n, p.graph_edges, options_.pose_graph)) {
      if (static_cast<int>(c.stations.size()) < options_.min_component_stations) continue;
      placed.insert(c.stations.begin(), c.stations.end());
      p.models.push_back(std::move(c));
    }
    if (p.models.empty()) {
      err_ << "error: no " << options_.min_component_stations
           << " stations are joined by valid relative motions: nothing to reconstruct ("
           << motions_.solved.size() << " motions solved, " << p.graph_edges.size() << " valid)\n";
      return false;
    }
    for (int s = 0; s < n; ++s) {
      if (placed.count(s) == 0) p.stations_in_no_model.push_back(StationName(s));
    }
    size_t num_warm = 0;
    if (pass == 1) {
      for (PoseGraphComponent& c : p.models) num_warm += StartFromFirstAdjustment(&c) ? 1 : 0;
    }
    Json sizes = Json::array();
    size_t num_inconsistent = 0;
    for (const PoseGraphComponent& c : p.models) {
      sizes.push_back(c.stations.size());
      num_inconsistent += c.inconsistent_edges.size();
    }
    p.poses_time = {log.name(),
                    log.Done(std::to_string(p.models.size()) + " model(s), stations " +
                             sizes.dump() + ", " + std::to_string(p.stations_in_no_model.size()) +
                             " stations in none; " +
                             (pass == 1 ? std::to_string(num_warm) +
                                              " started from the first adjustment; "
                                        : std::string()) +
                             std::to_string(num_inconsistent) +
                             " valid motions left out, far from the spanning tree's poses")};
    return true;
  }

  // 4. RANSAC triangulation of the tracks of COLMAP's verified matches, per
  // model, at the pose graph's poses.
  void TriangulateTracks(int pass) {
    StageLog log(out_, 4, pass == 0 ? "RANSAC triangulation" : "RANSAC triangulation again");
    MapperPass& p = last();
    for (const PoseGraphComponent& model : p.models) {
      p.points.push_back(TriangulateModel(model));
      p.num_tracks += p.points.back().tracks.size();
      for (const auto& point : p.points.back().points) p.num_points += point ? 1 : 0;
    }
    p.triangulation_time = {
        log.name(), log.Done(std::to_string(p.num_points) + " points from " +
                             std::to_string(p.num_tracks) + " tracks of at least " +
                             std::to_string(options_.triangulation.min_num_views) + " views")};
  }

  ModelPoints TriangulateModel(const PoseGraphComponent& model) {
    ModelPoints mp;
    for (int s : model.stations) {
      const Station& station = stations_.stations[static_cast<size_t>(s)];
      const Rigid3d& rig_from_world = model.rig_from_world[static_cast<size_t>(s)];
      for (StationCamera side : {kLeftCamera, kRightCamera}) {
        const auto id = station.image_id(side);
        if (!id) continue;
        mp.view_of_image[*id] = mp.views.size();
        mp.image_ids.push_back(*id);
        mp.views.push_back({side == kLeftCamera ? &stereo_.left : &stereo_.right,
                            side == kLeftCamera ? rig_from_world
                                                : stereo_.right_from_left * rig_from_world});
        keypoints_[*id] = db_->ReadKeypoints(*id);
      }
    }
    mp.tracks =
        BuildTracks(rows_, mp.image_ids, static_cast<size_t>(options_.triangulation.min_num_views));
    mp.points.resize(mp.tracks.size());
    ParallelFor(mp.tracks.size(), options_.num_threads, [&](size_t t) {
      std::vector<TrackObservation> observations;
      for (const TrackElement& e : mp.tracks[t]) {
        const std::vector<Keypoint>& kps = keypoints_.at(e.image_id);
        if (e.point2D_idx >= kps.size()) {
          throw std::runtime_error(paths_.database_path + ": a match refers to keypoint " +
                                   std::to_string(e.point2D_idx) + " of image " +
                                   std::to_string(e.image_id) + ", which has " +
                                   std::to_string(kps.size()));
        }
        observations.push_back({mp.view_of_image.at(e.image_id),
                                Eigen::Vector2d(kps[e.point2D_idx].x, kps[e.point2D_idx].y)});
      }
      mp.points[t] = TriangulateTrack(mp.views, observations, options_.triangulation, t);
    });
    return mp;
  }

  // 5. The joint bundle adjustment of each model (RefineJointly's rounds);
  // without it the models keep the pose graph's poses.
  void AdjustJointly(int pass) {
    StageLog log(out_, 5, pass == 0 ? "joint bundle adjustment (camera, LiDAR and joint residuals)"
                                    : "joint bundle adjustment again");
    MapperPass& p = last();
    // The image check's descriptors and the scans' grids are idle until the
    // next validation or the model check: not held through the adjustment's
    // peak (read back from the database, built again from the scans).
    ReleaseDescriptors(&image_evidence_);
    ReleaseGrids();
    p.lidar_from_rig.assign(p.models.size(), validation_extrinsic_);
    p.right_from_left.assign(p.models.size(), stereo_.right_from_left);
    if (options_.joint_bundle_adjustment) {
      if (!rig_.lidar_from_rig && pass == 0) {
        err_ << "warning: " << paths_.rig_config_path
             << ": no \"lidar\" extrinsic; the bundle adjustment uses the cameras only\n";
      }
      for (size_t c = 0; c < p.models.size(); ++c) {
        p.adjustments.push_back(AdjustModel(&p.models[c], &p.points[c], &p.lidar_from_rig[c],
                                            &p.right_from_left[c]));
      }
    }
    p.adjustment_time = {log.name(), log.Done(options_.joint_bundle_adjustment
                                                  ? std::to_string(p.models.size()) +
                                                        " model(s) refined"
                                                  : std::string("skipped (off in the options)"))};
  }

  // One model: the bundle problem from its points' inlier observations, the
  // rounds of RefineJointly with the scans' planes, then the refined poses,
  // extrinsic, right camera (rotation refined, baseline held) and points back.
  ModelAdjustment AdjustModel(PoseGraphComponent* model, ModelPoints* mp, Rigid3d* lidar_from_rig,
                              Rigid3d* right_from_left) {
    ModelAdjustment result;
    result.num_stations = model->stations.size();
    result.lidar_from_rig_before = *lidar_from_rig;
    result.right_from_left_before = *right_from_left;
    std::vector<size_t> track_of_point;
    JointBundleProblem problem = BundleProblemOf(*model, *mp, *lidar_from_rig, *right_from_left,
                                                 &track_of_point);
    JointRefinementOptions refinement = options_.refinement;
    refinement.num_threads = options_.num_threads;
    if (rig_.lidar_from_rig) {
      // The extrinsic is refined where the observations see it, against
      // rig.json's calibration and its uncertainty (both passes).
      problem.extrinsic_prior = ExtrinsicPriorOf(rig_);
      // The model's scans' planes (others null).
      ModelScanPlanes planes(scan_planes_.get(), model->stations, options_.num_threads, err_);
      result.refinement = RefineJointly(&problem, model->stations, &planes, refinement, &out_);
      // Holds the calibration test released were not the model's last word.
      const std::string released =
          result.refinement.holds_released_after_test > 0
              ? "; held at the given value there, then released: the calibration test found "
                "rig.json's value wrong"
              : "";
      for (const JointRefinementRound& r : result.refinement.rounds) {
        for (const auto& [direction, sigmas] : r.extrinsic_pulled) {
          err_ << "warning: " << paths_.rig_config_path << ": the observations pull lidar_from_rig "
               << std::to_string(sigmas).substr(0, 4) << " sigmas of its calibration along "
               << DescribeExtrinsicDirection(direction)
               << (released.empty() ? "; held at the given value there (scans distorted by the "
                                      "platform's motion? a calibration rougher than its "
                                      "lidar_from_rig_sigma says?)"
                                    : released)
               << "\n";
        }
        for (const ExtrinsicCrossCheck& check : r.extrinsic_cross_check) {
          if (check.supported) continue;
          err_ << "warning: " << paths_.rig_config_path << ": along "
               << DescribeExtrinsicDirection(check.direction)
               << " the LiDAR-LiDAR residuals put lidar_from_rig "
               << std::to_string(check.with_lidar_only).substr(0, 5)
               << " sigmas of its calibration away, the joint residuals "
               << std::to_string(check.with_joint_only).substr(0, 5)
               << (released.empty() ? "; held at the given value there (the scans' own geometry "
                                      "off, as a LiDAR's beam angles can be?)"
                                    : released)
               << "\n";
        }
      }
    } else {
      refinement.bundle.use_lidar = false;
      refinement.bundle.use_joint = false;
      const std::vector<const ScanPlanes*> none(stations_.stations.size(), nullptr);
      result.refinement = RefineJointly(&problem, model->stations, none, refinement, &out_);
    }
    model->rig_from_world = problem.rig_from_world;
    *lidar_from_rig = problem.lidar_from_rig;
    *right_from_left = problem.right_from_left;
    result.lidar_from_rig_after = *lidar_from_rig;
    result.right_from_left_after = *right_from_left;
    for (uint32_t id : mp->image_ids) {
      const StationImage& where = stations_.station_of_image.at(id);
      const Rigid3d& rig_from_world =
          problem.rig_from_world[static_cast<size_t>(where.station_index)];
      mp->views[mp->view_of_image.at(id)].cam_from_world =
          where.camera == kLeftCamera ? rig_from_world : *right_from_left * rig_from_world;
    }
    result.num_points = PointsFromProblem(problem, track_of_point, mp);
    return result;
  }

  // The bundle problem of a model: its poses, extrinsic and right camera,
  // each triangulated point with its inlier observations (track_of_point[p]:
  // the track of problem point p).
  JointBundleProblem BundleProblemOf(const PoseGraphComponent& model, const ModelPoints& mp,
                                     const Rigid3d& lidar_from_rig, const Rigid3d& right_from_left,
                                     std::vector<size_t>* track_of_point) const {
    JointBundleProblem problem;
    problem.rig_from_world = model.rig_from_world;
    problem.fixed_station = model.root;
    problem.lidar_from_rig = lidar_from_rig;
    problem.right_from_left = right_from_left;
    for (size_t t = 0; t < mp.tracks.size(); ++t) {
      if (!mp.points[t]) continue;
      const size_t p = problem.points_in_world.size();
      problem.points_in_world.push_back(mp.points[t]->point_in_world);
      track_of_point->push_back(t);
      for (size_t k : mp.points[t]->inliers) {
        const TrackElement& e = mp.tracks[t][k];
        const StationImage& where = stations_.station_of_image.at(e.image_id);
        const Camera& camera = where.camera == kLeftCamera ? stereo_.left : stereo_.right;
        const Keypoint& kp = keypoints_.at(e.image_id)[e.point2D_idx];
        BundleCameraObservation o;
        o.station = where.station_index;
        o.right = where.camera == kRightCamera;
        o.point = p;
        o.xy = camera.CamFromImg(Eigen::Vector2d(kp.x, kp.y));
        o.focal_px = camera.MeanFocalLength();
        o.image_id = e.image_id;
        o.point2D_idx = e.point2D_idx;
        problem.camera.push_back(o);
      }
    }
    return problem;
  }

  // The adjusted points back into the model: a point's surviving
  // observations make its track; with fewer than two it goes. Returns the
  // number of points kept.
  static size_t PointsFromProblem(const JointBundleProblem& problem,
                                  const std::vector<size_t>& track_of_point, ModelPoints* mp) {
    const std::vector<double> residuals = CameraResiduals(problem);
    std::vector<std::vector<size_t>> inliers(problem.points_in_world.size());
    std::vector<double> error_sum(problem.points_in_world.size(), 0);
    for (size_t k = 0; k < problem.camera.size(); ++k) {
      const BundleCameraObservation& o = problem.camera[k];
      const std::vector<TrackElement>& track = mp->tracks[track_of_point[o.point]];
      const TrackElement element{o.image_id, o.point2D_idx};
      const auto it = std::find(track.begin(), track.end(), element);
      inliers[o.point].push_back(static_cast<size_t>(it - track.begin()));
      error_sum[o.point] += residuals[k];
    }
    size_t num_points = 0;
    for (size_t p = 0; p < inliers.size(); ++p) {
      std::optional<TriangulatedTrack>& point = mp->points[track_of_point[p]];
      if (inliers[p].size() < 2) {
        point.reset();
        continue;
      }
      std::sort(inliers[p].begin(), inliers[p].end());
      point->point_in_world = problem.points_in_world[p];
      point->mean_error_px = error_sum[p] / inliers[p].size();
      point->inliers = std::move(inliers[p]);
      ++num_points;
    }
    return num_points;
  }

  // 6. Each model of the last pass into OUT/k (through a temporary folder
  // renamed into place) with its merged cloud and rig, then checked against
  // its own scans and images.
  void WriteModels() {
    const MapperPass& p = last();
    if (!p.stations_in_no_model.empty()) {
      err_ << "warning: " << p.stations_in_no_model.size() << " stations are in no model (e.g. "
           << p.stations_in_no_model.front() << "): no valid motion joins them to the others\n";
    }
    StageLog log(out_, 6, "output");
    fs::create_directories(paths_.output_path);
    ImageColors colors(paths_.image_path, err_);
    for (size_t c = 0; c < p.models.size(); ++c) {
      WrittenModel written = WriteModel(c, &colors);
      CheckModelAgainstScans(c, &written);
      CheckModelAgainstImages(c, &written);
      out_ << "      " << written.path << ": " << written.num_images << " images, "
           << written.num_points3D << " points, " << written.num_lidar_points << " LiDAR points";
      if (written.cloud_colored) {
        out_ << " (" << written.num_lidar_points_seen << " coloured from the images)";
      }
      out_ << "\n";
      written_.push_back(std::move(written));
    }
    output_time_ = {log.name(), log.Done(std::to_string(p.models.size()) + " model(s) written")};
  }

  WrittenModel WriteModel(size_t c, ImageColors* colors) {
    const MapperPass& p = last();
    SparseModel model = SparseModelOf(p.points[c], colors);
    if (options_.rigs_and_frames) AddRigAndFrames(c, &model);
    WrittenModel written;
    written.path = paths_.output_path + "/" + std::to_string(c);
    const std::string temp_path = paths_.output_path + "/." + std::to_string(c) + ".writing";
    fs::remove_all(temp_path);
    WriteSparseModel(model, temp_path, options_.format);
    PointCloud cloud = MergeScans(p.models[c].stations, stations_, p.models[c].rig_from_world,
                                  p.lidar_from_rig[c], options_.cloud_voxel_size, err_);
    if (!cloud.points.empty() && !colors->empty_path()) {
      written.num_lidar_points_seen = ColorCloud(c, model, colors, &cloud);
    }
    if (!cloud.points.empty()) WritePly(temp_path + "/lidar_cloud.ply", cloud);
    RigConfig model_rig = rig_;
    if (rig_.lidar_from_rig) model_rig.lidar_from_rig = p.lidar_from_rig[c];
    // The right camera as refined (the reference camera's cam_from_rig is
    // the identity: the rig frame is the left camera's).
    for (RigCameraConfig& camera : model_rig.cameras) {
      if (!camera.ref_sensor) camera.cam_from_rig = p.right_from_left[c];
    }
    WriteRigConfig(model_rig, temp_path + "/rig.json");
    fs::rename(temp_path, written.path);
    written.num_images = model.images.size();
    written.num_points3D = model.points3D.size();
    written.num_observations = model.NumObservations();
    double error_sum = 0;
    for (const auto& [id, point] : model.points3D) error_sum += point.error;
    written.mean_reprojection_error_px =
        model.points3D.empty() ? 0.0 : error_sum / model.points3D.size();
    written.num_lidar_points = cloud.points.size();
    written.cloud_colored = cloud.has_colors();
    for (const auto& [s, images] : ImagesByStation(model)) {
      const Image& image = images.Reference();
      written.station_centers.push_back(
          {StationName(s), image.name, image.cam_from_world.Inverse().translation});
    }
    return written;
  }

  // A model's images by station (index order): its left and right image,
  // either possibly absent.
  struct StationImages {
    const Image* left = nullptr;
    const Image* right = nullptr;
    // The left image, or the right one where only that is in the model.
    const Image& Reference() const { return left ? *left : *right; }
  };
  std::map<int, StationImages> ImagesByStation(const SparseModel& model) const {
    std::map<int, StationImages> by_station;
    for (const auto& [id, image] : model.images) {
      const StationImage& where = stations_.station_of_image.at(id);
      StationImages& images = by_station[where.station_index];
      (where.camera == kLeftCamera ? images.left : images.right) = &image;
    }
    return by_station;
  }

  // The merged cloud of model c coloured from its images (the nearest
  // station whose image sees a point gives its colour); returns how many
  // points an image sees.
  size_t ColorCloud(size_t c, const SparseModel& model, ImageColors* colors, PointCloud* cloud) {
    const MapperPass& p = last();
    std::vector<ColoringStation> list;
    for (const auto& [s, images] : ImagesByStation(model)) {
      ColoringStation station;
      station.center = images.Reference().cam_from_world.Inverse().translation;
      for (const Image* image : {images.left, images.right}) {  // left first
        if (image == nullptr) continue;
        station.views.push_back(
            {image->name, model.cameras.at(image->camera_id), image->cam_from_world});
      }
      const Station& scan = stations_.stations[static_cast<size_t>(s)];
      if (scan.has_scan()) {
        station.scan_path = scan.lidar_path;
        station.world_from_lidar =
            (p.lidar_from_rig[c] * p.models[c].rig_from_world[static_cast<size_t>(s)]).Inverse();
      }
      list.push_back(std::move(station));
    }
    CloudColoringOptions coloring;
    coloring.num_threads = options_.num_threads;
    const CloudColoringStats stats = ColorCloudFromImages(list, coloring, colors, cloud, err_);
    return stats.num_seen;
  }

  // COLMAP 3.12's rig and frames of model c: rig 1 is the stereo pair (the
  // left camera the reference, the rig frame its frame), frame k + 1 the
  // k-th station of the model with its images. A station with only its
  // right image in the model takes its rig pose from that image.
  void AddRigAndFrames(size_t c, SparseModel* model) const {
    const MapperPass& p = last();
    // Only the rigs and frames change below: the images stay where they are.
    const std::map<int, StationImages> images_of_station = ImagesByStation(*model);
    std::optional<uint32_t> left_camera, right_camera;
    for (const auto& [s, images] : images_of_station) {
      if (images.left) left_camera = images.left->camera_id;
      if (images.right) right_camera = images.right->camera_id;
    }
    if (left_camera && right_camera && *left_camera == *right_camera) {
      throw std::runtime_error(
          paths_.database_path + ": database camera " + std::to_string(*left_camera) +
          " is used by left and right images; a rig (--Output.rigs_and_frames 1) needs each side "
          "to have its own camera (apply_rig)");
    }
    Rig rig;
    rig.rig_id = 1;
    rig.ref_camera_id = left_camera.value_or(right_camera.value_or(0));
    if (left_camera && right_camera) rig.sensors.push_back({*right_camera, true, p.right_from_left[c]});
    model->rigs = {rig};
    uint32_t frame_id = 1;
    for (const auto& [s, images] : images_of_station) {
      Frame frame;
      frame.frame_id = frame_id++;
      frame.rig_id = rig.rig_id;
      for (const Image* image : {images.left, images.right}) {
        if (image) frame.image_ids.push_back(image->image_id);
      }
      const Rigid3d& cam_from_world = images.Reference().cam_from_world;
      frame.rig_from_world = images.left || !left_camera
                                 ? cam_from_world
                                 : p.right_from_left[c].Inverse() * cam_from_world;
      model->frames.push_back(std::move(frame));
    }
  }

  // A model's images, cameras and points in COLMAP's form, each point
  // coloured from the first image of its track.
  SparseModel SparseModelOf(const ModelPoints& mp, ImageColors* colors) const {
    SparseModel model;
    for (uint32_t id : mp.image_ids) {
      const DatabaseImage& db_image = image_by_id_.at(id);
      const StationImage& where = stations_.station_of_image.at(id);
      Camera camera = where.camera == kLeftCamera ? stereo_.left : stereo_.right;
      camera.camera_id = db_image.camera_id;
      const auto existing = model.cameras.find(camera.camera_id);
      if (existing != model.cameras.end() && (existing->second.params != camera.params ||
                                              existing->second.model_id != camera.model_id)) {
        throw std::runtime_error(paths_.database_path + ": database camera " +
                                 std::to_string(camera.camera_id) +
                                 " is used by left and right images with different rig "
                                 "intrinsics; give each side its own camera (apply_rig)");
      }
      model.cameras[camera.camera_id] = camera;
      Image image;
      image.image_id = id;
      image.camera_id = db_image.camera_id;
      image.name = db_image.name;
      image.cam_from_world = mp.views[mp.view_of_image.at(id)].cam_from_world;
      for (const Keypoint& kp : keypoints_.at(id)) {
        Point2D point;
        point.xy = Eigen::Vector2d(kp.x, kp.y);
        image.points2D.push_back(point);
      }
      model.images[id] = std::move(image);
    }
    uint64_t next_id = 1;
    for (size_t t = 0; t < mp.tracks.size(); ++t) {
      if (!mp.points[t]) continue;
      const TriangulatedTrack& tri = *mp.points[t];
      Point3D point;
      point.xyz = tri.point_in_world;
      point.error = tri.mean_error_px;
      for (size_t k : tri.inliers) {
        const TrackElement& e = mp.tracks[t][k];
        point.track.push_back(e);
        model.images.at(e.image_id).points2D[e.point2D_idx].point3D_id = next_id;
      }
      const TrackElement& first = mp.tracks[t][tri.inliers.front()];
      point.color = colors->At(model.images.at(first.image_id).name,
                               model.images.at(first.image_id).points2D[first.point2D_idx].xy);
      model.points3D[next_id++] = std::move(point);
    }
    model.CheckConsistency();
    return model;
  }

  // The model against its own scans: stations it puts together whose scans
  // disagree (one's surfaces in the other's free space).
  void CheckModelAgainstScans(size_t c, WrittenModel* written) {
    if (!validation_.grid_check || !rig_.lidar_from_rig) return;
    const MapperPass& p = last();
    const double range = validation_.grid.EffectiveMaxRange();
    written->lidar_contradictions = FindModelScanContradictions(
        p.models[c].stations, p.models[c].rig_from_world, Grids(), p.lidar_from_rig[c], range,
        options_.model_contradiction_ratio, options_.num_threads,
        &written->num_scan_pairs_checked, options_.model_check_max_rotation_deg);
    if (written->lidar_contradictions.empty()) return;
    const PairValidation& first = written->lidar_contradictions.front();
    err_ << "warning: model " << c << " contradicts its own LiDAR: "
         << written->lidar_contradictions.size() << " of " << written->num_scan_pairs_checked
         << " station pairs it puts within " << range << " m of each other, views within "
         << options_.model_check_max_rotation_deg << " deg, have scans that disagree (r_c at most "
         << std::to_string(options_.model_contradiction_ratio).substr(0, 4) << " one way, e.g. "
         << StationName(first.station_i) << "-" << StationName(first.station_j)
         << "); some of its stations may be placed wrong\n";
  }

  // And against its images: the image check at the model's relative poses,
  // for the station pairs it puts within the grids' range (where the scans
  // cannot tell a shift along a flat wall, the images can).
  void CheckModelAgainstImages(size_t c, WrittenModel* written) {
    if (!validation_.image_check || image_evidence_.stations.empty()) return;
    ReloadDescriptors(*db_, &image_evidence_);
    const MapperPass& p = last();
    const std::vector<PairValidation> contradictions = FindModelImageContradictions(
        p.models[c].stations, p.models[c].rig_from_world, image_evidence_, validation_.image,
        validation_.grid.EffectiveMaxRange(), options_.model_check_max_rotation_deg,
        options_.num_threads, &written->num_image_pairs_checked);
    written->num_image_contradicting = contradictions.size();
    if (contradictions.empty() ||
        static_cast<double>(contradictions.size()) <=
            options_.model_image_contradiction_share *
                static_cast<double>(written->num_image_pairs_checked)) {
      return;
    }
    const PairValidation& first = contradictions.front();
    err_ << "warning: model " << c << " contradicts its own images: " << contradictions.size()
         << " of " << written->num_image_pairs_checked
         << " station pairs it puts near each other fail the image check at the model's poses "
            "(e.g. "
         << StationName(first.station_i) << "-" << StationName(first.station_j) << " ("
         << first.image.reason << ")); some of its stations may be placed wrong\n";
  }

  // report.json, from the stages' results.
  void WriteReport() const {
    Json report = {{"database_path", paths_.database_path},
                   {"image_path", paths_.image_path},
                   {"lidar_path", paths_.lidar_path},
                   {"rig_config_path", paths_.rig_config_path},
                   {"output_path", paths_.output_path},
                   {"joint_bundle_adjustment", options_.joint_bundle_adjustment}};
    Json& stages = report["stages"];
    auto add = [&stages](const StageTime& time, Json counts) {
      counts["seconds"] = time.seconds;
      stages[time.name] = std::move(counts);
    };
    add(motions_time_, {{"num_stations", stations_.stations.size()},
                        {"num_stations_with_scan", num_with_scan_},
                        {"num_candidate_pairs", motions_.num_candidates},
                        {"num_solved", motions_.solved.size()},
                        {"num_failed", motions_.failed.size()}});
    for (const MapperPass& p : passes_) {
      add(p.validation_time, ValidationReport(p));
      add(p.poses_time, PosesReport(p));
      add(p.triangulation_time, {{"num_tracks", p.num_tracks}, {"num_points", p.num_points}});
      Json models = Json::array();
      for (const ModelAdjustment& a : p.adjustments) models.push_back(AdjustmentReport(a));
      add(p.adjustment_time, {{"models", models}});
    }
    add(output_time_, {{"num_models", written_.size()}});
    if (first_pass_change_m_ >= 0) {
      report["lidar_from_rig_change_first_pass"] = {{"translation_m", first_pass_change_m_},
                                                    {"rotation_deg", first_pass_change_deg_}};
    }
    Json models = Json::array();
    for (size_t c = 0; c < written_.size(); ++c) models.push_back(ModelReport(c));
    report["models"] = models;
    report["final_validation"] = ValidationReport(last());
    if (validation_.backbone_check) report["lidar_backbone"] = BackboneToJson(backbone_, stations_);
    report["stations_in_no_model"] = last().stations_in_no_model;
    report["warnings"] = err_.lines();
    report["total_seconds"] = SecondsSince(start_);
    const std::string report_path = paths_.output_path + "/report.json";
    WriteFileAtomically(report_path, "the report",
                        [&](std::ostream& file) { file << report.dump(2) << "\n"; });
    out_ << "report: " << report_path << "\n";
  }

  Json ValidationReport(const MapperPass& p) const {
    const RejectionCounts counts = CountRejections(p.validations);
    Json rejected = Json::array();
    for (const PairValidation& v : p.validations) {
      if (!v.valid) rejected.push_back(PairValidationToJson(v, stations_));
    }
    return {{"num_valid", counts.valid},
            {"num_rejected_by_grid", counts.grid},
            {"num_rejected_by_image", counts.image},
            {"num_rejected_by_cycles", counts.cycle},
            {"rejected_pairs", rejected}};
  }

  Json PosesReport(const MapperPass& p) const {
    Json sizes = Json::array();
    Json inconsistent = Json::array();
    for (const PoseGraphComponent& c : p.models) {
      sizes.push_back(c.stations.size());
      for (size_t e : c.inconsistent_edges) {
        inconsistent.push_back({{"station_i", StationName(p.graph_edges[e].station_i)},
                                {"station_j", StationName(p.graph_edges[e].station_j)}});
      }
    }
    return {{"num_models", p.models.size()},
            {"stations_per_model", sizes},
            {"stations_in_no_model", p.stations_in_no_model},
            {"motions_inconsistent_with_tree", inconsistent}};
  }

  static Json AdjustmentReport(const ModelAdjustment& a) {
    Json rounds = Json::array();
    for (const JointRefinementRound& r : a.refinement.rounds) {
      rounds.push_back({{"num_camera", r.num_camera},
                        {"num_lidar", r.num_lidar},
                        {"num_joint", r.num_joint},
                        {"removed_camera", r.removed.camera},
                        {"removed_lidar", r.removed.lidar},
                        {"removed_joint", r.removed.joint},
                        {"removed_points", r.removed.points},
                        {"before", StatsJson(r.before)},
                        {"after", StatsJson(r.after)},
                        {"final_cost", r.final_cost},
                        {"right_rotation_refined", r.right_rotation_refined},
                        {"right_turn_deg", r.right_turn_deg},
                        {"right_turn_px", r.right_turn_px},
                        {"lidar_from_rig_step_m", r.extrinsic_step_m},
                        {"lidar_from_rig_step_deg", r.extrinsic_step_deg}});
    }
    // The round whose solve fitted nothing better and was undone (not in
    // `rounds`), with its residuals before and after that solve.
    Json undone = Json();
    if (a.refinement.undone_round > 0) {
      undone = {{"round", a.refinement.undone_round},
                {"before", StatsJson(a.refinement.undone_before)},
                {"after", StatsJson(a.refinement.undone_after)}};
    }
    // The calibration test after the rounds: the residuals with the refined
    // extrinsic and with rig.json's held, and which one the model keeps.
    Json calibration_test = Json();
    if (a.refinement.extrinsic_fit.tested) {
      const JointRefinementResult::ExtrinsicFitTest& t = a.refinement.extrinsic_fit;
      calibration_test = {{"refined", StatsJson(t.refined)},
                           {"given", StatsJson(t.given)},
                           {"gain", t.gain},
                           {"refined_kept", t.refined_kept},
                           {"solve_seconds", t.solve_seconds}};
    }
    const Rigid3d change = a.lidar_from_rig_after * a.lidar_from_rig_before.Inverse();
    // What the last round knew of the extrinsic: its standard deviations per
    // axis (rotation of lidar_from_rig about the LiDAR's axes, translation
    // of lidar_from_rig), the directions held and those the observations
    // pulled too far.
    Json extrinsic = Json();
    if (!a.refinement.rounds.empty() && a.refinement.rounds.back().extrinsic.estimated) {
      const ExtrinsicObservability& o = a.refinement.rounds.back().extrinsic;
      Json held = Json::array(), pulled = Json::array(), disagreed = Json::array(),
           released = Json::array();
      for (const Vector6d& d : o.held) held.push_back(DescribeExtrinsicDirection(d));
      for (const JointRefinementRound& r : a.refinement.rounds) {
        for (const auto& [direction, sigmas] : r.extrinsic_pulled) {
          pulled.push_back({{"direction", DescribeExtrinsicDirection(direction)}, {"sigmas", sigmas}});
        }
        for (const ExtrinsicCrossCheck& check : r.extrinsic_holds_released) {
          if (check.supported) continue;
          released.push_back(DescribeExtrinsicDirection(check.direction));
        }
        for (const ExtrinsicCrossCheck& check : r.extrinsic_cross_check) {
          if (check.supported) continue;
          disagreed.push_back({{"direction", DescribeExtrinsicDirection(check.direction)},
                               {"change_sigmas", check.change},
                               {"lidar_lidar_alone_sigmas", check.with_lidar_only},
                               {"joint_alone_sigmas", check.with_joint_only},
                               {"lidar_lidar_alone_sigma", check.sigma_lidar_only},
                               {"joint_alone_sigma", check.sigma_joint_only},
                               {"sigma_of_difference", check.sigma}});
        }
      }
      // Along the change at the last round's start, what each half of the
      // scans made of it.
      const ExtrinsicHalvesComparison& h = a.refinement.rounds.back().extrinsic_halves;
      Json halves = Json();
      if (h.compared) {
        halves = {{"second_half_from_station_index", h.split_station},
                  {"direction", h.change > 0 ? DescribeExtrinsicDirection(h.direction) : ""},
                  {"change_sigmas", h.change},
                  {"first_half_sigmas", h.first},
                  {"second_half_sigmas", h.second},
                  {"first_half_sigma", h.sigma_first},
                  {"second_half_sigma", h.sigma_second},
                  {"chi_square", h.chi_square},
                  {"num_directions", h.num_directions}};
      }
      extrinsic = {{"sigma_rotation_deg", {o.sigma[0], o.sigma[1], o.sigma[2]}},
                   {"sigma_translation_m", {o.sigma[3], o.sigma[4], o.sigma[5]}},
                   {"num_directions_observed", 6 - o.held.size()},
                   {"held", held},
                   {"pulled_beyond_the_calibration", pulled},
                   {"residual_kinds_disagree", disagreed},
                   {"holds_released_for_the_images", released},
                   {"halves_of_the_scans", halves}};
    }
    return {{"num_stations", a.num_stations},
            {"num_points", a.num_points},
            {"residuals_before", StatsJson(a.refinement.initial, true)},
            {"residuals_after", StatsJson(a.refinement.final, true)},
            {"rounds", rounds},
            {"undone_round", undone},
            {"rounds_settled", a.refinement.rounds_settled},
            {"holds_released_after_calibration_test", a.refinement.holds_released_after_test},
            {"lidar_from_rig_before", a.lidar_from_rig_before.ToParams()},
            {"lidar_from_rig_after", a.lidar_from_rig_after.ToParams()},
            {"lidar_from_rig_change_m", change.translation.norm()},
            {"lidar_from_rig_change_deg", RotationAngleDeg(change.rotation)},
            {"lidar_from_rig_observability", extrinsic},
            {"lidar_from_rig_calibration_test", calibration_test},
            {"right_from_left_before", a.right_from_left_before.ToParams()},
            {"right_from_left_after", a.right_from_left_after.ToParams()},
            {"right_from_left_change_deg",
             RotationDistanceDeg(a.right_from_left_before.rotation,
                                 a.right_from_left_after.rotation)}};
  }

  Json ModelReport(size_t c) const {
    const WrittenModel& w = written_[c];
    const PoseGraphComponent& model = last().models[c];
    Json contradictions = Json::array();
    for (const PairValidation& v : w.lidar_contradictions) {
      contradictions.push_back(PairValidationToJson(v, stations_));
    }
    Json stations = Json::array();
    for (const WrittenModel::StationCenter& s : w.station_centers) {
      stations.push_back({{"name", s.name},
                          {"image", s.image_name},
                          {"center", {s.center.x(), s.center.y(), s.center.z()}}});
    }
    const std::vector<PoseGraphEdge>& edges = last().graph_edges;
    auto pairs = [&](const std::vector<size_t>& indices) {
      Json list = Json::array();
      for (size_t e : indices) {
        list.push_back({StationName(edges[e].station_i), StationName(edges[e].station_j)});
      }
      return list;
    };
    return {{"path", w.path},
            {"stations", stations},
            {"pose_graph_edges", pairs(model.edges)},
            {"pose_graph_edges_left_out", pairs(model.inconsistent_edges)},
            {"lidar_contradictions",
             {{"num_station_pairs_checked", w.num_scan_pairs_checked},
              {"num_contradicting", w.lidar_contradictions.size()},
              {"pairs", contradictions}}},
            {"image_contradictions",
             {{"num_station_pairs_checked", w.num_image_pairs_checked},
              {"num_contradicting", w.num_image_contradicting}}},
            {"num_stations", model.stations.size()},
            {"num_images", w.num_images},
            {"num_points3D", w.num_points3D},
            {"num_observations", w.num_observations},
            {"mean_reprojection_error_px", w.mean_reprojection_error_px},
            {"num_lidar_points", w.num_lidar_points},
            {"num_lidar_points_colored_from_images",
             w.cloud_colored ? Json(w.num_lidar_points_seen) : Json()},
            {"pose_graph_initial_cost", model.initial_cost},
            {"pose_graph_final_cost", model.final_cost}};
  }

  const LidarMapperPaths& paths_;
  const LidarMapperOptions& options_;
  std::ostream& out_;
  RecordingStream err_;  // the caller's error stream; its warnings go into the report too
  Clock::time_point start_;
  // The inputs (stage 1).
  RigConfig rig_;
  std::optional<Database> db_;
  std::map<uint32_t, DatabaseImage> image_by_id_;
  StationSet stations_;
  size_t num_with_scan_ = 0;
  StereoRig stereo_;
  std::vector<TwoViewGeometryRow> rows_;
  PairValidationOptions validation_;  // the options, less the checks the rig cannot support
  // The motions (stage 1) and what the passes share.
  RelativeMotionsResult motions_;
  std::vector<MotionEdge> edges_;
  StageTime motions_time_;
  Rigid3d validation_extrinsic_;  // the rig's, then the largest model's refined one
  StationGrids grids_;                  // of the first pass, reused in the second
  LidarBackbone backbone_;              // of the first pass (LiDAR only), reused in the second
  bool grids_released_ = false;         // freed through an adjustment (Grids() rebuilds)
  StationImageEvidence image_evidence_;  // at the last pass's extrinsic
  std::map<uint32_t, std::vector<Keypoint>> keypoints_;
  std::unique_ptr<ScanPlanesCache> scan_planes_;
  double first_pass_change_m_ = -1, first_pass_change_deg_ = -1;  // -1: one pass only
  // The passes (stages 2 to 5) and the output (stage 6).
  std::vector<MapperPass> passes_;
  std::vector<WrittenModel> written_;
  StageTime output_time_;
};

}  // namespace

bool CheckOutputFolder(const std::string& output_path, std::string* error) {
  auto fail = [&](const std::string& message) {
    if (error) *error = output_path + ": " + message;
    return false;
  };
  std::error_code ec;
  const fs::file_status status = fs::status(output_path, ec);
  if (fs::exists(status)) {
    if (!fs::is_directory(status)) return fail("exists and is not a folder");
    // Anything a mapper run writes: numbered models (and their temporaries),
    // the report. A stale OUT/1 beside a new OUT/0 would read as one run.
    for (const fs::directory_entry& entry : fs::directory_iterator(output_path, ec)) {
      std::string name = entry.path().filename().string();
      bool temporary = false;
      if (name.size() > 9 && name.front() == '.' && name.substr(name.size() - 8) == ".writing") {
        name = name.substr(1, name.size() - 9);
        temporary = true;
      }
      const bool numbered = !name.empty() && std::all_of(name.begin(), name.end(), [](char c) {
        return c >= '0' && c <= '9';
      });
      if (numbered && temporary) {
        return fail("the output folder holds " + entry.path().filename().string() +
                    ", the unfinished model of an interrupted run (any model beside it may "
                    "lack its report); remove the folder or choose another one");
      }
      if (numbered || name == "report.json") {
        return fail("the output folder already holds a model or a report (" +
                    entry.path().filename().string() + "); choose another one");
      }
    }
    if (ec) return fail("cannot list the output folder: " + ec.message());
  }
  // Created now, and written to once (the report's temporary), so that a
  // folder that cannot take the output fails before the work, not after it.
  try {
    CheckCanWrite(output_path + "/report.json", "the mapper's report");
  } catch (const std::runtime_error& e) {
    if (error) *error = e.what();
    return false;
  }
  return true;
}

bool LidarMapperPaths::Check(std::string* error) const {
  for (const auto& [what, path] : {std::pair<const char*, const std::string&>{
                                       "the database path", database_path},
                                   {"the rig config path", rig_config_path},
                                   {"the output path", output_path}}) {
    if (path.empty()) {
      if (error) *error = std::string(what) + " is empty";
      return false;
    }
  }
  return true;
}

int RunLidarMapper(const LidarMapperPaths& paths, const LidarMapperOptions& options,
                   std::ostream& out, std::ostream& err) {
  std::error_code ec;
  const bool existed = paths.output_path.empty() || fs::exists(paths.output_path, ec);
  const int status = LidarMapper(paths, options, out, err).Run();
  // A failed run leaves no empty output folder of its own making (remove
  // takes a folder only when it is empty).
  if (status != 0 && !existed) fs::remove(paths.output_path, ec);
  return status;
}

}  // namespace colmap_lidar
