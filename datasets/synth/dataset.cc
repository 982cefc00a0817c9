#include "datasets/synth/dataset.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <mutex>
#include <ostream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>
#include <stb_image_write.h>

#include "base/csv.h"
#include "base/parallel.h"
#include "colmap_ext/sparse_model.h"
#include "lidar/scan_io.h"
#include "colmap_ext/rig_config.h"

namespace colmap_lidar::synth {
namespace {

namespace fs = std::filesystem;

void WritePng(const std::string& path, const RenderedView& view) {
  if (stbi_write_png(path.c_str(), view.width, view.height, 3, view.rgb.data(),
                     view.width * 3) == 0) {
    throw std::runtime_error(path + ": cannot write PNG");
  }
}

RigConfig MakeRigConfig(const World& world, const Rigid3d& lidar_from_rig) {
  RigConfig rig;
  RigCameraConfig left, right;
  left.image_prefix = "left/";
  left.ref_sensor = true;
  left.camera_model_id = world.left_camera.model_id;
  left.camera_params = world.left_camera.params;
  right.image_prefix = "right/";
  right.cam_from_rig = world.right_from_left;
  right.camera_model_id = world.right_camera.model_id;
  right.camera_params = world.right_camera.params;
  rig.cameras = {left, right};
  rig.lidar_from_rig = lidar_from_rig;
  return rig;
}

// lidar_from_rig as a user's first guess: rotation off by `deg` about a
// random axis, translation off by `metres` in a random direction.
Rigid3d PerturbedExtrinsic(const Rigid3d& truth, double metres, double deg, uint32_t seed) {
  std::mt19937 rng(static_cast<uint32_t>(Hash(seed, 0xe47)));
  std::normal_distribution<double> n(0, 1);
  const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  const Eigen::Vector3d shift = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(deg * M_PI / 180, axis)) * truth.rotation,
                 truth.translation + metres * shift);
}

SparseModel GroundTruthModel(const World& world) {
  SparseModel model;
  model.cameras = {{1, world.left_camera}, {2, world.right_camera}};
  uint32_t image_id = 1;
  for (const Station& station : world.stations) {
    for (int side = 0; side < 2; ++side) {
      Image image;
      image.image_id = image_id++;
      image.camera_id = side == 0 ? 1 : 2;
      image.name = (side == 0 ? "left/" : "right/") + station.name + ".png";
      image.cam_from_world = side == 0 ? station.rig_from_world
                                       : world.right_from_left * station.rig_from_world;
      model.images[image.image_id] = image;
    }
  }
  return model;
}

// Fraction of the surface points seen by station i (a grid of pixels of
// both its images) that an image of station j sees too, unoccluded, from a
// direction within kMaxViewAngleDeg and a distance within a factor of
// kMaxScaleRatio of station i's: surface both could match features on.
constexpr double kMaxViewAngleDeg = 40;
constexpr double kMaxScaleRatio = 2;
struct Overlap {
  int i, j;
  double i_in_j, j_in_i;
};

// Also fills `signs_seen`: per station, the sign designs that cover at
// least 1% of its surface samples.
std::vector<Overlap> ComputeOverlaps(const World& world, double max_depth,
                                     std::vector<std::set<uint32_t>>* signs_seen) {
  constexpr int kGridU = 32, kGridV = 24;
  const Camera* cameras[2] = {&world.left_camera, &world.right_camera};
  auto cam_from_world = [&](int station, int side) {
    const Rigid3d& rig = world.stations[static_cast<size_t>(station)].rig_from_world;
    return side == 0 ? rig : world.right_from_left * rig;
  };
  const int n = static_cast<int>(world.stations.size());
  // Surface samples of every station, with the centre that saw them.
  struct Sample {
    Eigen::Vector3d point, seen_from;
  };
  std::vector<std::vector<Sample>> samples(static_cast<size_t>(n));
  signs_seen->assign(static_cast<size_t>(n), {});
  // Rays from a station only meet primitives near it: a point at depth up
  // to max_depth lies within 2 max_depth for fields of view up to 120 deg.
  std::vector<std::vector<int>> near(static_cast<size_t>(n));
  for (int s = 0; s < n; ++s) {
    near[static_cast<size_t>(s)] =
        world.scene.PrimitivesNear(cam_from_world(s, 0).Inverse().translation, 2 * max_depth);
  }
  for (int s = 0; s < n; ++s) {
    std::map<uint32_t, int> sign_samples;
    for (int side = 0; side < 2; ++side) {
      const Rigid3d world_from_cam = cam_from_world(s, side).Inverse();
      for (int gv = 0; gv < kGridV; ++gv) {
        for (int gu = 0; gu < kGridU; ++gu) {
          const Eigen::Vector2d pixel((gu + 0.5) * cameras[side]->width / kGridU,
                                      (gv + 0.5) * cameras[side]->height / kGridV);
          const Eigen::Vector3d ray =
              world_from_cam.rotation * cameras[side]->CamFromImg(pixel).homogeneous();
          Hit hit;
          if (world.scene.Intersect(world_from_cam.translation, ray, max_depth,
                                    &near[static_cast<size_t>(s)], &hit)) {
            samples[static_cast<size_t>(s)].push_back({hit.point, world_from_cam.translation});
            if (const Decal* decal = world.scene.DecalAt(hit)) ++sign_samples[decal->design];
          }
        }
      }
    }
    for (const auto& [design, count] : sign_samples) {
      if (count >= 0.01 * 2 * kGridU * kGridV) (*signs_seen)[static_cast<size_t>(s)].insert(design);
    }
  }
  const double min_cos_angle = std::cos(kMaxViewAngleDeg * M_PI / 180);
  auto seen_by = [&](const Sample& sample, int station) {
    const Eigen::Vector3d& point = sample.point;
    const Eigen::Vector3d from_i = sample.seen_from - point;
    for (int side = 0; side < 2; ++side) {
      const Rigid3d cam = cam_from_world(station, side);
      const Eigen::Vector3d from_j = cam.Inverse().translation - point;
      const double ratio = from_j.norm() / from_i.norm();
      if (ratio > kMaxScaleRatio || ratio < 1 / kMaxScaleRatio ||
          from_i.dot(from_j) < min_cos_angle * from_i.norm() * from_j.norm()) {
        continue;
      }
      const Eigen::Vector3d in_cam = cam * point;
      if (in_cam.z() < 0.1 || in_cam.z() > max_depth) continue;
      const Eigen::Vector2d uv = cameras[side]->ImgFromCam(in_cam.hnormalized());
      if (!(uv.x() >= 0 && uv.y() >= 0 && uv.x() <= cameras[side]->width &&
            uv.y() <= cameras[side]->height)) {
        continue;
      }
      const Eigen::Vector3d center = cam.Inverse().translation;
      Hit hit;
      const Eigen::Vector3d direction = point - center;
      if (world.scene.Intersect(center, direction, 1.0 + 1e-3,
                                &near[static_cast<size_t>(station)], &hit) &&
          hit.t > 0.99) {
        return true;
      }
    }
    return false;
  };
  std::vector<Overlap> overlaps;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const double distance = (cam_from_world(i, 0).Inverse().translation -
                               cam_from_world(j, 0).Inverse().translation).norm();
      if (distance > 30.0) continue;
      auto fraction = [&](int a, int b) {
        const auto& points = samples[static_cast<size_t>(a)];
        if (points.empty()) return 0.0;
        size_t seen = 0;
        for (const Sample& p : points) seen += seen_by(p, b) ? 1 : 0;
        return static_cast<double>(seen) / static_cast<double>(points.size());
      };
      const double i_in_j = fraction(i, j), j_in_i = fraction(j, i);
      if (i_in_j > 0 || j_in_i > 0) overlaps.push_back({i, j, i_in_j, j_in_i});
    }
  }
  return overlaps;
}

void WriteTextFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  if (!out) throw std::runtime_error(path + ": cannot write");
}

// Moves the finished folder `temp` to `target`, replacing an existing one
// only if `overwrite` is set.
void MoveIntoPlace(const fs::path& temp, const fs::path& target, bool overwrite) {
  if (fs::exists(target)) {
    if (fs::is_directory(target) && fs::is_empty(target)) {
      fs::remove(target);
    } else if (overwrite) {
      const fs::path old = target.string() + ".old-" + std::to_string(getpid());
      fs::rename(target, old);
      fs::rename(temp, target);
      fs::remove_all(old);
      return;
    } else {
      throw std::runtime_error(target.string() + ": exists and is not empty (pass overwrite)");
    }
  }
  fs::rename(temp, target);
}

}  // namespace

bool SynthOptions::Check(std::string* error) const {
  if (!world.Check(error) || !lidar.Check(error)) return false;
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (!(render.max_depth > 1)) return fail("render max_depth must be above 1 m");
  if (!(render.noise_sigma >= 0 && render.noise_sigma < 64)) {
    return fail("image noise must be in [0, 64) grey levels");
  }
  if (!(lidar_perturbation_m >= 0 && lidar_perturbation_m < 10)) {
    return fail("lidar_perturbation_m must be in [0, 10)");
  }
  if (!(lidar_perturbation_deg >= 0 && lidar_perturbation_deg <= 180)) {
    return fail("lidar_perturbation_deg must be in [0, 180]");
  }
  return true;
}

SynthSummary WriteSynthDataset(const SynthOptions& options, const std::string& output_path,
                               std::ostream* log) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&start] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  const fs::path target = fs::absolute(output_path).lexically_normal();
  if (fs::exists(target) && !options.overwrite &&
      !(fs::is_directory(target) && fs::is_empty(target))) {
    throw std::runtime_error(target.string() +
                             ": exists and is not empty; choose another output_path or "
                             "pass --overwrite");
  }
  const fs::path temp = target.string() + ".tmp-" + std::to_string(getpid());
  try {
    fs::create_directories(temp / "images" / "left");
    fs::create_directories(temp / "images" / "right");
    fs::create_directories(temp / "lidar");
    fs::create_directories(temp / "ground_truth");
  } catch (const fs::filesystem_error& e) {
    throw std::runtime_error(temp.parent_path().string() +
                             ": cannot create the output folder: " + e.code().message());
  }

  try {
    const World world = BuildWorld(options.world);
    const int n = static_cast<int>(world.stations.size());
    if (log) {
      *log << "[synth] " << TrajectoryName(options.world.trajectory) << ": " << n
           << " stations, spacing " << std::fixed << std::setprecision(2) << world.spacing
           << " m, " << world.scene.primitives().size() << " primitives, "
           << world.sign_stations.size() << " repeated signs\n";
    }
    const CameraRays left_rays(world.left_camera), right_rays(world.right_camera);
    stbi_write_png_compression_level = 6;

    std::atomic<int> done{0};
    std::atomic<size_t> num_points{0};
    std::mutex mutex;
    ParallelFor(static_cast<size_t>(n), options.num_threads, [&](size_t index) {
      const int s = static_cast<int>(index);
      const Station& station = world.stations[static_cast<size_t>(s)];
      const Rigid3d right_from_world = world.right_from_left * station.rig_from_world;
      WritePng((temp / "images/left" / (station.name + ".png")).string(),
               RenderView(world.scene, left_rays, station.rig_from_world, options.render,
                          Hash(options.world.seed, 0x1e57, s)));
      WritePng((temp / "images/right" / (station.name + ".png")).string(),
               RenderView(world.scene, right_rays, right_from_world, options.render,
                          Hash(options.world.seed, 0x7157, s)));
      const PointCloud scan =
          SimulateScan(world.scene, world.lidar_from_rig * station.rig_from_world,
                       options.lidar, Hash(options.world.seed, 0x11da, s));
      WritePcd((temp / "lidar" / (station.name + ".pcd")).string(), scan);
      num_points += scan.size();
      const int finished = ++done;
      if (log && (finished == n || finished % std::max(1, n / 10) == 0)) {
        std::lock_guard<std::mutex> lock(mutex);
        *log << "[synth] rendered " << finished << "/" << n << " stations ("
             << std::setprecision(1) << elapsed() << " s)\n";
      }
    });

    WriteRigConfig(MakeRigConfig(world, PerturbedExtrinsic(world.lidar_from_rig,
                                                           options.lidar_perturbation_m,
                                                           options.lidar_perturbation_deg,
                                                           options.world.seed)),
                   (temp / "rig.json").string());
    WriteRigConfig(MakeRigConfig(world, world.lidar_from_rig),
                   (temp / "ground_truth" / "rig.json").string());
    WriteSparseModel(GroundTruthModel(world), (temp / "ground_truth").string(),
                     ModelFormat::kText);

    std::vector<std::set<uint32_t>> signs_seen;
    const std::vector<Overlap> overlaps =
        ComputeOverlaps(world, options.render.max_depth, &signs_seen);
    std::vector<std::vector<std::string>> rows;
    for (const Overlap& o : overlaps) {
      rows.push_back({world.stations[static_cast<size_t>(o.i)].name,
                      world.stations[static_cast<size_t>(o.j)].name, CsvField("%.4g", o.i_in_j),
                      CsvField("%.4g", o.j_in_i)});
    }
    WriteCsvTable((temp / "ground_truth" / "overlap.csv").string(), "overlap table",
                  "station_i,station_j,fraction_i_in_j,fraction_j_in_i", rows);

    nlohmann::ordered_json info = {
        {"generator", "colmap_lidar_synth"},
        {"trajectory", TrajectoryName(options.world.trajectory)},
        {"num_stations", n},
        {"seed", options.world.seed},
        {"station_spacing_m", world.spacing},
        {"standoff_m", options.world.standoff},
        {"sign_height_spread_m", options.world.sign_height_spread},
        {"baseline_m", options.world.baseline},
        {"image_size", {options.world.width, options.world.height}},
        {"horizontal_fov_deg", options.world.horizontal_fov_deg},
        {"lidar_range_noise_m", options.lidar.range_noise},
        {"lidar_perturbation_m", options.lidar_perturbation_m},
        {"lidar_perturbation_deg", options.lidar_perturbation_deg},
        {"sign_stations", nlohmann::json::array()},
        {"sign_designs_seen", nlohmann::ordered_json::object()},
    };
    if (options.world.trajectory == Trajectory::kFacade) {  // other datasets unchanged
      info["panel_spacing_m"] = options.world.PanelSpacingOrDefault();
      info["panel_designs"] = options.world.panel_designs;
    }
    for (int s : world.sign_stations) {
      info["sign_stations"].push_back(world.stations[static_cast<size_t>(s)].name);
    }
    for (int s = 0; s < n; ++s) {
      const std::set<uint32_t>& designs = signs_seen[static_cast<size_t>(s)];
      if (!designs.empty()) {
        info["sign_designs_seen"][world.stations[static_cast<size_t>(s)].name] = designs;
      }
    }
    WriteTextFile((temp / "ground_truth" / "synth.json").string(), info.dump(2) + "\n");

    MoveIntoPlace(temp, target, options.overwrite);
    SynthSummary summary;
    summary.num_stations = n;
    summary.num_images = 2 * n;
    summary.num_scans = n;
    summary.num_lidar_points = num_points;
    summary.station_spacing = world.spacing;
    summary.sign_stations = world.sign_stations;
    summary.num_overlapping_pairs = overlaps.size();
    if (log) {
      *log << "[synth] wrote " << target.string() << ": " << summary.num_images << " images, "
           << summary.num_scans << " scans (" << num_points << " points), "
           << overlaps.size() << " overlapping station pairs, " << std::setprecision(1)
           << elapsed() << " s\n";
    }
    return summary;
  } catch (...) {
    std::error_code ignored;
    fs::remove_all(temp, ignored);
    throw;
  }
}

}  // namespace colmap_lidar::synth
