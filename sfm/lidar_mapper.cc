#include "sfm/lidar_mapper.h"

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
#include <stb_image.h>

#include "base/atomic_file.h"
#include "base/parallel.h"
#include "lidar/cell_key.h"
#include "lidar/scan_io.h"
#include "colmap_ext/rig_config.h"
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
          {"success_rate", number(v.cycle_checked, v.cycle.success_rate)}};
}

// Logs the start of a stage and, from Done(), its time.
class Stage {
 public:
  Stage(std::ostream& out, int number, const char* name, Json* report)
      : out_(out), name_(name), report_(report), start_(Clock::now()) {
    out_ << "[" << number << "/6] " << name << "\n" << std::flush;
  }
  // Logs `summary` with the stage's time and records both in the report.
  void Done(const std::string& summary, Json counts) {
    const double seconds = std::chrono::duration<double>(Clock::now() - start_).count();
    out_ << "      " << summary << " (" << std::fixed;
    out_.precision(1);
    out_ << seconds << " s)\n" << std::flush;
    out_.unsetf(std::ios::fixed);
    counts["seconds"] = seconds;
    (*report_)["stages"][name_] = std::move(counts);
  }

 private:
  std::ostream& out_;
  std::string name_;
  Json* report_;
  Clock::time_point start_;
};

// Colours of keypoints from the images, loaded lazily; grey where an image
// cannot be read (one warning per image).
class ImageColors {
 public:
  ImageColors(std::string image_path, std::ostream& err)
      : image_path_(std::move(image_path)), err_(err) {}
  Eigen::Matrix<uint8_t, 3, 1> At(const std::string& name, const Eigen::Vector2d& pixel) {
    Eigen::Matrix<uint8_t, 3, 1> grey(128, 128, 128);
    if (image_path_.empty()) return grey;
    auto it = images_.find(name);
    if (it == images_.end()) {
      Loaded loaded;
      int channels = 0;
      unsigned char* data = stbi_load((image_path_ + "/" + name).c_str(), &loaded.width,
                                      &loaded.height, &channels, 3);
      if (data == nullptr) {
        err_ << "warning: " << image_path_ << "/" << name
             << ": cannot read the image; its points are grey\n";
      } else {
        loaded.rgb.assign(data, data + static_cast<size_t>(loaded.width) * loaded.height * 3);
        stbi_image_free(data);
      }
      it = images_.emplace(name, std::move(loaded)).first;
    }
    const Loaded& image = it->second;
    // COLMAP's convention: the centre of the top-left pixel is (0.5, 0.5).
    const int x = static_cast<int>(std::floor(pixel.x()));
    const int y = static_cast<int>(std::floor(pixel.y()));
    if (image.rgb.empty() || x < 0 || y < 0 || x >= image.width || y >= image.height) return grey;
    const size_t offset = (static_cast<size_t>(y) * image.width + x) * 3;
    return {image.rgb[offset], image.rgb[offset + 1], image.rgb[offset + 2]};
  }

 private:
  struct Loaded {
    int width = 0, height = 0;
    std::vector<unsigned char> rgb;
  };
  std::string image_path_;
  std::ostream& err_;
  std::map<std::string, Loaded> images_;
};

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

// One model's images (views) and points, as triangulation made them and the
// bundle adjustment refines them.
struct ModelPoints {
  std::vector<uint32_t> image_ids;
  std::map<uint32_t, size_t> view_of_image;
  std::vector<TriangulationView> views;
  std::vector<std::vector<TrackElement>> tracks;
  std::vector<std::optional<TriangulatedTrack>> points;
};

// The scans' plane patches, each read and indexed once for every model and
// both passes of the mapper; a scan that cannot be read is warned about once
// and leaves its station without LiDAR residuals.
class ScanPlanesCache {
 public:
  ScanPlanesCache(const StationSet& stations, const ScanPlanesOptions& options)
      : stations_(stations),
        options_(options),
        planes_(stations.stations.size()),
        tried_(stations.stations.size(), 0) {}

  // By station index: the planes of the `wanted` stations that have a usable
  // scan, null for every other station. Reads the missing ones in parallel.
  std::vector<const ScanPlanes*> For(const std::vector<int>& wanted, int num_threads,
                                     std::ostream& err) {
    std::mutex err_mutex;
    ParallelFor(wanted.size(), num_threads, [&](size_t k) {
      const size_t s = static_cast<size_t>(wanted[k]);
      const Station& station = stations_.stations[s];
      if (tried_[s] || !station.has_scan()) return;
      tried_[s] = 1;
      try {
        planes_[s] = std::make_unique<ScanPlanes>(ReadScan(station.lidar_path).points, options_);
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(err_mutex);
        err << "warning: " << e.what() << "; the station has no LiDAR residuals\n";
      }
    });
    std::vector<const ScanPlanes*> result(planes_.size(), nullptr);
    for (int s : wanted) result[static_cast<size_t>(s)] = planes_[static_cast<size_t>(s)].get();
    return result;
  }

 private:
  const StationSet& stations_;
  ScanPlanesOptions options_;
  std::vector<std::unique_ptr<ScanPlanes>> planes_;
  std::vector<char> tried_;  // char, not bool: written from several threads
};

Json StatsJson(const JointBundleStats& stats) {
  auto one = [](const ResidualStats& r) {
    return Json{{"count", r.count}, {"rms", r.rms}, {"median", r.median}};
  };
  return {{"camera_px", one(stats.camera)}, {"lidar_m", one(stats.lidar)},
          {"joint_m", one(stats.joint)}};
}

// Stage 5 for one component: the triangulated points and their inlier
// observations, the scans' planes, the rounds of RefineJointly; then the
// refined poses, lidar_from_rig, the right camera's right_from_left (its
// rotation refined, its baseline held), points and tracks back into the
// component.
// Returns the component's part of the report.
Json AdjustComponent(const StationSet& stations, const StereoRig& stereo, const RigConfig& rig,
                     const LidarMapperOptions& options,
                     const std::map<uint32_t, std::vector<Keypoint>>& keypoints,
                     ScanPlanesCache* scan_planes, PoseGraphComponent* component,
                     ModelPoints* mp, Rigid3d* lidar_from_rig, Rigid3d* right_from_left,
                     std::ostream& out, std::ostream& err) {
  JointBundleProblem problem;
  problem.rig_from_world = component->rig_from_world;
  problem.fixed_station = component->root;
  problem.lidar_from_rig = *lidar_from_rig;
  problem.right_from_left = *right_from_left;
  std::vector<size_t> track_of_point;
  for (size_t t = 0; t < mp->tracks.size(); ++t) {
    if (!mp->points[t]) continue;
    const size_t p = problem.points_in_world.size();
    problem.points_in_world.push_back(mp->points[t]->point_in_world);
    track_of_point.push_back(t);
    for (size_t k : mp->points[t]->inliers) {
      const TrackElement& e = mp->tracks[t][k];
      const StationImage& where = stations.station_of_image.at(e.image_id);
      const Camera& camera = where.camera == kLeftCamera ? stereo.left : stereo.right;
      const Keypoint& kp = keypoints.at(e.image_id)[e.point2D_idx];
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

  // The component's scans' planes (others null).
  std::vector<const ScanPlanes*> planes(stations.stations.size(), nullptr);
  JointRefinementOptions refinement = options.refinement;
  refinement.num_threads = options.num_threads;
  if (rig.lidar_from_rig) {
    planes = scan_planes->For(component->stations, options.num_threads, err);
  } else {
    refinement.bundle.use_lidar = false;
    refinement.bundle.use_joint = false;
  }
  const Rigid3d lidar_before = *lidar_from_rig;
  const Rigid3d right_before = *right_from_left;
  const JointRefinementResult result =
      RefineJointly(&problem, component->stations, planes, refinement, &out);

  // Back into the component: poses, the extrinsic, the views.
  component->rig_from_world = problem.rig_from_world;
  *lidar_from_rig = problem.lidar_from_rig;
  *right_from_left = problem.right_from_left;
  for (uint32_t id : mp->image_ids) {
    const StationImage& where = stations.station_of_image.at(id);
    const Rigid3d& rig_from_world =
        problem.rig_from_world[static_cast<size_t>(where.station_index)];
    mp->views[mp->view_of_image.at(id)].cam_from_world =
        where.camera == kLeftCamera ? rig_from_world : *right_from_left * rig_from_world;
  }
  // Points: their surviving observations make the tracks; fewer than two
  // and the point goes.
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
  Json rounds = Json::array();
  for (const JointRefinementRound& r : result.rounds) {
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
                      {"right_turn_px", r.right_turn_px}});
  }
  const Rigid3d change = *lidar_from_rig * lidar_before.Inverse();
  // The turn is in the rounds' log lines (RefineJointly); here, the report.
  const double right_change_deg =
      RotationDistanceDeg(right_before.rotation, right_from_left->rotation);
  return {{"num_stations", component->stations.size()},
          {"num_points", num_points},
          {"residuals_before", StatsJson(result.initial)},
          {"residuals_after", StatsJson(result.final)},
          {"rounds", rounds},
          {"lidar_from_rig_before", lidar_before.ToParams()},
          {"lidar_from_rig_after", lidar_from_rig->ToParams()},
          {"lidar_from_rig_change_m", change.translation.norm()},
          {"lidar_from_rig_change_deg", RotationAngleDeg(change.rotation)},
          {"right_from_left_before", right_before.ToParams()},
          {"right_from_left_after", right_from_left->ToParams()},
          {"right_from_left_change_deg", right_change_deg}};
}

}  // namespace

int RunLidarMapper(const LidarMapperPaths& paths, const LidarMapperOptions& options,
                   std::ostream& out, std::ostream& err) {
  try {
    std::string error;
    if (!options.Check(&error)) {
      err << "error: " << error << "\n";
      return 2;
    }
    for (const auto& [flag, path] : {std::pair<const char*, const std::string&>{"--database_path", paths.database_path},
                                     {"--rig_config", paths.rig_config_path},
                                     {"--output_path", paths.output_path}}) {
      if (path.empty()) {
        err << "error: " << flag << " is required\n";
        return 2;
      }
    }
    if (fs::exists(paths.output_path + "/0")) {
      err << "error: " << paths.output_path
          << "/0 exists: the output folder already holds a model; choose another one\n";
      return 1;
    }
    Json report = {{"database_path", paths.database_path},
                   {"image_path", paths.image_path},
                   {"lidar_path", paths.lidar_path},
                   {"rig_config_path", paths.rig_config_path},
                   {"output_path", paths.output_path},
                   {"joint_bundle_adjustment", options.joint_bundle_adjustment}};
    const auto total_start = Clock::now();

    // 1. Stations and relative motions.
    Stage stage1(out, 1, "stations and relative motions", &report);
    const RigConfig rig = ReadRigConfig(paths.rig_config_path);
    const Database db = Database::Open(paths.database_path, Database::Mode::kReadOnly);
    const std::vector<DatabaseImage> images = db.ReadAllImages();
    const StationSet stations = GroupImagesIntoStations(images, rig, paths.lidar_path);
    LogStationWarnings(stations, paths.rig_config_path, err);
    const StereoRig stereo = StereoRigFromConfig(rig, db, stations);
    RelativeMotionsOptions motion_options = options.motions;
    motion_options.num_threads = options.num_threads;
    const RelativeMotionsResult motions = SolveRelativeMotions(db, stations, stereo, motion_options, &err);
    size_t num_with_scan = 0;
    for (const Station& s : stations.stations) num_with_scan += s.has_scan() ? 1 : 0;
    stage1.Done(std::to_string(stations.stations.size()) + " stations (" +
                    std::to_string(num_with_scan) + " with a scan); " +
                    std::to_string(motions.solved.size()) + " of " +
                    std::to_string(motions.num_candidates) + " candidate pairs solved",
                {{"num_stations", stations.stations.size()},
                 {"num_stations_with_scan", num_with_scan},
                 {"num_candidate_pairs", motions.num_candidates},
                 {"num_solved", motions.solved.size()},
                 {"num_failed", motions.failed.size()}});

    // Stages 2 to 5; once more when the bundle adjustment moved lidar_from_rig
    // noticeably, since the grid check depends on the extrinsic (a 2 degree
    // error moves a cell 10 m away by 35 cm) and the first pass may have
    // rejected correct motions with it.
    PairValidationOptions validation = options.validation;
    validation.num_threads = options.num_threads;
    if (!rig.lidar_from_rig && validation.grid_check) {
      err << "warning: " << paths.rig_config_path
          << ": no \"lidar\" extrinsic; the grid check is skipped\n";
      validation.grid_check = false;
    }
    if (!rig.lidar_from_rig) validation.image_check = false;  // no depth for the images
    std::vector<MotionEdge> edges;
    for (const StationPairMotion& m : motions.solved) {
      edges.push_back({m.station_i, m.station_j, m.motion.left_j_from_left_i});
    }
    const std::vector<TwoViewGeometryRow> rows = db.ReadAllTwoViewGeometries();
    std::map<uint32_t, DatabaseImage> image_by_id;
    for (const DatabaseImage& image : images) image_by_id[image.image_id] = image;
    std::map<uint32_t, std::vector<Keypoint>> keypoints;
    std::vector<PoseGraphComponent> kept;
    std::vector<ModelPoints> model_points;
    std::vector<Rigid3d> lidar_from_rig_of;
    std::vector<Rigid3d> right_from_left_of;
    std::vector<std::string> left_out;  // stations in no model, of the last pass
    StationGrids grids;                 // of the first pass, reused in the second
    StationImageEvidence image_evidence;  // of the last pass's extrinsic
    ScanPlanesCache scan_planes(stations, options.planes);
    Rigid3d validation_extrinsic = rig.lidar_from_rig.value_or(Rigid3d());
    const int num_passes = options.revalidate && validation.grid_check &&
                                   options.joint_bundle_adjustment &&
                                   options.refinement.bundle.refine_lidar_from_rig
                               ? 2
                               : 1;
    for (int pass = 0; pass < num_passes; ++pass) {
      if (pass == 1) {
        // The extrinsic of the largest model.
        const Rigid3d change = lidar_from_rig_of.front() * validation_extrinsic.Inverse();
        const double change_deg = RotationAngleDeg(change.rotation);
        const double change_m = change.translation.norm();
        report["lidar_from_rig_change_first_pass"] = {{"translation_m", change_m},
                                                      {"rotation_deg", change_deg}};
        if (change_deg < options.revalidate_min_rotation_deg &&
            change_m < options.revalidate_min_translation_m) {
          break;
        }
        out << "      lidar_from_rig moved by " << change_m << " m and " << change_deg
            << " deg: the stages again from the validation, with the refined extrinsic\n";
        validation_extrinsic = lidar_from_rig_of.front();
      }
      // 2. Validation.
      Stage stage2(out, 2,
                   pass == 0 ? "validation (grid consistency, triplet cycles)"
                             : "validation again, with the refined lidar_from_rig",
                   &report);
      // The grids do not depend on the extrinsic: built in the first pass only.
      // The image check's depth images do: built again with the refined one.
      std::vector<PairValidation> validations;
      if (pass == 0) {
        StationPairsValidation first = ValidateStationPairsWithScans(
            stations, edges, validation_extrinsic, validation, &err, &db, &stereo);
        grids = std::move(first.grids);
        image_evidence = std::move(first.images);
        validations = std::move(first.validations);
      } else {
        // The features of the first pass stay; only the depth images move.
        if (validation.image_check) {
          BuildDepthImages(stations, validation_extrinsic, validation.image,
                           validation.num_threads, &err, &image_evidence);
        }
        validations = ValidateStationPairs(edges, grids, validation_extrinsic, validation, &err,
                                           validation.image_check ? &image_evidence : nullptr);
      }
      size_t grid_rejected = 0, image_rejected = 0, cycle_rejected = 0;
      Json rejected = Json::array();
      for (const PairValidation& v : validations) {
        const std::string by = v.RejectedBy();
        grid_rejected += by == "grid" ? 1 : 0;
        image_rejected += by == "image" ? 1 : 0;
        cycle_rejected += by == "cycle" ? 1 : 0;
        if (!v.valid) rejected.push_back(PairValidationToJson(v, stations));
      }
      const size_t num_valid = validations.size() - static_cast<size_t>(rejected.size());
      stage2.Done(std::to_string(num_valid) + " valid; rejected by the grid check " +
                      std::to_string(grid_rejected) + ", by the image check " +
                      std::to_string(image_rejected) + ", by the cycle check " +
                      std::to_string(cycle_rejected),
                  {{"num_valid", num_valid},
                   {"num_rejected_by_grid", grid_rejected},
                   {"num_rejected_by_image", image_rejected},
                   {"num_rejected_by_cycles", cycle_rejected},
                   {"rejected_pairs", rejected}});

      // 3. Global poses.
      Stage stage3(out, 3,
                   pass == 0 ? "global poses (spanning tree, pose graph)" : "global poses again",
                   &report);
      std::vector<PoseGraphEdge> graph_edges;
      for (size_t m = 0; m < motions.solved.size(); ++m) {
        if (!validations[m].valid) continue;
        const StationPairMotion& motion = motions.solved[m];
        graph_edges.push_back({motion.station_i, motion.station_j, motion.motion.left_j_from_left_i,
                               static_cast<double>(std::max(1, motion.motion.num_correspondences))});
      }
      PoseGraphOptions pose_graph = options.pose_graph;
      const int n = static_cast<int>(stations.stations.size());
      std::vector<PoseGraphComponent> components = EstimateGlobalPoses(n, graph_edges, pose_graph);
      kept.clear();
      std::set<int> placed;
      for (PoseGraphComponent& c : components) {
        if (static_cast<int>(c.stations.size()) < options.min_component_stations) continue;
        for (int s : c.stations) placed.insert(s);
        kept.push_back(std::move(c));
      }
      if (kept.empty()) {
        err << "error: no " << options.min_component_stations
            << " stations are joined by valid relative motions: nothing to reconstruct ("
            << motions.solved.size() << " motions solved, " << num_valid << " valid)\n";
        return 1;
      }
      left_out.clear();
      for (int s = 0; s < n; ++s) {
        if (placed.count(s) == 0) left_out.push_back(stations.stations[static_cast<size_t>(s)].name);
      }
      Json sizes = Json::array();
      for (const PoseGraphComponent& c : kept) sizes.push_back(c.stations.size());
      Json inconsistent = Json::array();
      for (const PoseGraphComponent& c : kept) {
        for (size_t e : c.inconsistent_edges) {
          inconsistent.push_back(
              {{"station_i", stations.stations[static_cast<size_t>(graph_edges[e].station_i)].name},
               {"station_j", stations.stations[static_cast<size_t>(graph_edges[e].station_j)].name}});
        }
      }
      stage3.Done(std::to_string(kept.size()) + " model(s), stations " + sizes.dump() + ", " +
                      std::to_string(left_out.size()) + " stations in none; " +
                      std::to_string(inconsistent.size()) +
                      " valid motions left out, far from the spanning tree's poses",
                  {{"num_models", kept.size()}, {"stations_per_model", sizes},
                   {"stations_in_no_model", left_out},
                   {"motions_inconsistent_with_tree", inconsistent}});

      // 4. RANSAC triangulation.
      Stage stage4(out, 4, pass == 0 ? "RANSAC triangulation" : "RANSAC triangulation again",
                   &report);
      model_points.assign(kept.size(), ModelPoints());
      size_t num_tracks = 0, num_points = 0;
      for (size_t c = 0; c < kept.size(); ++c) {
        ModelPoints& mp = model_points[c];
        for (int s : kept[c].stations) {
          const Station& station = stations.stations[static_cast<size_t>(s)];
          const Rigid3d& rig_from_world = kept[c].rig_from_world[static_cast<size_t>(s)];
          for (StationCamera side : {kLeftCamera, kRightCamera}) {
            const auto id = station.image_id(side);
            if (!id) continue;
            mp.view_of_image[*id] = mp.views.size();
            mp.image_ids.push_back(*id);
            mp.views.push_back({side == kLeftCamera ? &stereo.left : &stereo.right,
                                side == kLeftCamera ? rig_from_world
                                                    : stereo.right_from_left * rig_from_world});
            keypoints[*id] = db.ReadKeypoints(*id);
          }
        }
        mp.tracks = BuildTracks(rows, mp.image_ids,
                                static_cast<size_t>(options.triangulation.min_num_views));
        mp.points.resize(mp.tracks.size());
        ParallelFor(mp.tracks.size(), options.num_threads, [&](size_t t) {
          std::vector<TrackObservation> observations;
          for (const TrackElement& e : mp.tracks[t]) {
            const std::vector<Keypoint>& kps = keypoints.at(e.image_id);
            if (e.point2D_idx >= kps.size()) {
              throw std::runtime_error(paths.database_path + ": a match refers to keypoint " +
                                       std::to_string(e.point2D_idx) + " of image " +
                                       std::to_string(e.image_id) + ", which has " +
                                       std::to_string(kps.size()));
            }
            observations.push_back({mp.view_of_image.at(e.image_id),
                                    Eigen::Vector2d(kps[e.point2D_idx].x, kps[e.point2D_idx].y)});
          }
          mp.points[t] = TriangulateTrack(mp.views, observations, options.triangulation, t);
        });
        num_tracks += mp.tracks.size();
        for (const auto& p : mp.points) num_points += p ? 1 : 0;
      }
      stage4.Done(std::to_string(num_points) + " points from " + std::to_string(num_tracks) +
                      " tracks of at least " + std::to_string(options.triangulation.min_num_views) +
                      " views",
                  {{"num_tracks", num_tracks}, {"num_points", num_points}});

      // 5. Joint bundle adjustment.
      Stage stage5(out, 5,
                   pass == 0 ? "joint bundle adjustment (camera, LiDAR and joint residuals)"
                             : "joint bundle adjustment again",
                   &report);
      lidar_from_rig_of.assign(kept.size(), validation_extrinsic);
      right_from_left_of.assign(kept.size(), stereo.right_from_left);
      Json adjusted = Json::array();
      if (options.joint_bundle_adjustment) {
        if (!rig.lidar_from_rig && pass == 0) {
          err << "warning: " << paths.rig_config_path
              << ": no \"lidar\" extrinsic; the bundle adjustment uses the cameras only\n";
        }
        for (size_t c = 0; c < kept.size(); ++c) {
          adjusted.push_back(AdjustComponent(stations, stereo, rig, options, keypoints,
                                             &scan_planes, &kept[c], &model_points[c],
                                             &lidar_from_rig_of[c], &right_from_left_of[c],
                                             out, err));
        }
      }
      stage5.Done(options.joint_bundle_adjustment
                      ? std::to_string(kept.size()) + " model(s) refined"
                      : std::string("skipped (--BundleAdjustment.skip)"),
                  {{"models", adjusted}});
    }

    // Warned once, for the pass that makes the models.
    if (!left_out.empty()) {
      err << "warning: " << left_out.size() << " stations are in no model (e.g. " << left_out.front()
          << "): no valid motion joins them to the others\n";
    }

    // 6. Output.
    Stage stage6(out, 6, "output", &report);
    fs::create_directories(paths.output_path);
    ImageColors colors(paths.image_path, err);
    Json models = Json::array();
    for (size_t c = 0; c < kept.size(); ++c) {
      const ModelPoints& mp = model_points[c];
      SparseModel model;
      for (uint32_t id : mp.image_ids) {
        const DatabaseImage& db_image = image_by_id.at(id);
        const StationImage& where = stations.station_of_image.at(id);
        Camera camera = where.camera == kLeftCamera ? stereo.left : stereo.right;
        camera.camera_id = db_image.camera_id;
        const auto existing = model.cameras.find(camera.camera_id);
        if (existing != model.cameras.end() && (existing->second.params != camera.params ||
                                                existing->second.model_id != camera.model_id)) {
          throw std::runtime_error(paths.database_path + ": database camera " +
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
        for (const Keypoint& kp : keypoints.at(id)) {
          Point2D p;
          p.xy = Eigen::Vector2d(kp.x, kp.y);
          image.points2D.push_back(p);
        }
        model.images[id] = std::move(image);
      }
      uint64_t next_id = 1;
      double error_sum = 0;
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
        point.color = colors.At(model.images.at(first.image_id).name,
                                model.images.at(first.image_id).points2D[first.point2D_idx].xy);
        error_sum += tri.mean_error_px;
        model.points3D[next_id++] = std::move(point);
      }
      model.CheckConsistency();
      const std::string final_path = paths.output_path + "/" + std::to_string(c);
      const std::string temp_path = paths.output_path + "/." + std::to_string(c) + ".writing";
      fs::remove_all(temp_path);
      WriteSparseModel(model, temp_path, options.format);
      const PointCloud cloud = MergeScans(kept[c].stations, stations, kept[c].rig_from_world,
                                          lidar_from_rig_of[c], options.cloud_voxel_size, err);
      if (!cloud.points.empty()) WritePly(temp_path + "/lidar_cloud.ply", cloud);
      RigConfig model_rig = rig;
      if (rig.lidar_from_rig) model_rig.lidar_from_rig = lidar_from_rig_of[c];
      // The right camera as refined (the reference camera's cam_from_rig is
      // the identity: the rig frame is the left camera's).
      for (RigCameraConfig& camera : model_rig.cameras) {
        if (!camera.ref_sensor) camera.cam_from_rig = right_from_left_of[c];
      }
      WriteRigConfig(model_rig, temp_path + "/rig.json");
      fs::rename(temp_path, final_path);
      // The model against its own scans: stations it puts together whose
      // scans disagree (one's surfaces in the other's free space).
      Json contradictions = Json::array();
      size_t num_scan_pairs_checked = 0;
      if (validation.grid_check && rig.lidar_from_rig) {
        for (const PairValidation& v : FindModelScanContradictions(
                 kept[c].stations, kept[c].rig_from_world, grids, lidar_from_rig_of[c],
                 validation.grid.EffectiveMaxRange(), options.model_contradiction_ratio,
                 options.num_threads, &num_scan_pairs_checked,
                 options.model_check_max_rotation_deg)) {
          contradictions.push_back(PairValidationToJson(v, stations));
        }
        if (!contradictions.empty()) {
          err << "warning: model " << c << " contradicts its own LiDAR: " << contradictions.size()
              << " of " << num_scan_pairs_checked << " station pairs it puts within "
              << validation.grid.EffectiveMaxRange()
              << " m of each other, views within " << options.model_check_max_rotation_deg
              << " deg, have scans that disagree (r_c at most "
              << std::to_string(options.model_contradiction_ratio).substr(0, 4) << " one way, e.g. "
              << contradictions.front()["station_i"].get<std::string>() << "-"
              << contradictions.front()["station_j"].get<std::string>()
              << "); some of its stations may be placed wrong\n";
        }
      }
      // And against its images: the image check at the model's relative
      // poses, for the station pairs it puts within the grids' range (where
      // the scans cannot tell a shift along a flat wall, the images can).
      size_t num_image_pairs_checked = 0, num_image_contradicting = 0;
      std::string image_example;
      if (validation.image_check && !image_evidence.stations.empty()) {
        const std::vector<PairValidation> image_contradictions = FindModelImageContradictions(
            kept[c].stations, kept[c].rig_from_world, image_evidence, validation.image,
            validation.grid.EffectiveMaxRange(), options.model_check_max_rotation_deg,
            options.num_threads, &num_image_pairs_checked);
        num_image_contradicting = image_contradictions.size();
        if (!image_contradictions.empty()) {
          const PairValidation& first = image_contradictions.front();
          image_example = stations.stations[static_cast<size_t>(first.station_i)].name + "-" +
                          stations.stations[static_cast<size_t>(first.station_j)].name + " (" +
                          first.image.reason + ")";
        }
        if (num_image_contradicting > 0 &&
            static_cast<double>(num_image_contradicting) >
                options.model_image_contradiction_share *
                    static_cast<double>(num_image_pairs_checked)) {
          err << "warning: model " << c << " contradicts its own images: " << num_image_contradicting
              << " of " << num_image_pairs_checked
              << " station pairs it puts near each other fail the image check at the model's "
                 "poses (e.g. "
              << image_example << "); some of its stations may be placed wrong\n";
        }
      }
      models.push_back({{"path", final_path},
                        {"lidar_contradictions",
                         {{"num_station_pairs_checked", num_scan_pairs_checked},
                          {"num_contradicting", contradictions.size()},
                          {"pairs", contradictions}}},
                        {"image_contradictions",
                         {{"num_station_pairs_checked", num_image_pairs_checked},
                          {"num_contradicting", num_image_contradicting}}},
                        {"num_stations", kept[c].stations.size()},
                        {"num_images", model.images.size()},
                        {"num_points3D", model.points3D.size()},
                        {"num_observations", model.NumObservations()},
                        {"mean_reprojection_error_px",
                         model.points3D.empty() ? 0.0 : error_sum / model.points3D.size()},
                        {"num_lidar_points", cloud.points.size()},
                        {"pose_graph_initial_cost", kept[c].initial_cost},
                        {"pose_graph_final_cost", kept[c].final_cost}});
      out << "      " << final_path << ": " << model.images.size() << " images, "
          << model.points3D.size() << " points, " << cloud.points.size() << " LiDAR points\n";
    }
    report["models"] = models;
    report["total_seconds"] = std::chrono::duration<double>(Clock::now() - total_start).count();
    stage6.Done(std::to_string(kept.size()) + " model(s) written", {{"num_models", kept.size()}});
    const std::string report_path = paths.output_path + "/report.json";
    WriteFileAtomically(report_path, "the report",
                        [&](std::ostream& file) { file << report.dump(2) << "\n"; });
    out << "report: " << report_path << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace colmap_lidar
