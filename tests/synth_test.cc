#include <filesystem>
#include <fstream>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "colmap_ext/sparse_model.h"
#include "stereo_rig/rig_config.h"
#include "tests/test_support.h"
#include "tools/synth/dataset.h"
#include "tools/synth/render.h"
#include "tools/synth/world.h"

namespace colmap_lidar::synth {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

// A small, quick dataset: low-resolution images and a sparse LiDAR sweep.
SynthOptions SmallOptions(int num_stations, Trajectory trajectory, uint32_t seed) {
  SynthOptions options;
  options.world.num_stations = num_stations;
  options.world.trajectory = trajectory;
  options.world.seed = seed;
  options.world.width = 256;
  options.world.height = 192;
  options.lidar.azimuth_step_deg = 2.0;
  options.lidar.num_motor_steps = 8;
  return options;
}

Camera Resized(const Camera& camera, int width, int height) {
  Camera out = camera;
  const double scale = static_cast<double>(width) / camera.width;
  out.width = width;
  out.height = height;
  for (int k = 0; k < 4; ++k) out.params[k] *= scale;
  return out;
}

TEST(Synth, SameOptionsGiveByteIdenticalFiles) {
  TempDir dir;
  SynthOptions options = SmallOptions(5, Trajectory::kLoop, 3);
  options.num_threads = 1;
  WriteSynthDataset(options, dir.File("a"), nullptr);
  options.num_threads = 2;
  WriteSynthDataset(options, dir.File("b"), nullptr);
  size_t num_files = 0;
  for (const auto& entry : fs::recursive_directory_iterator(dir.File("a"))) {
    if (!entry.is_regular_file()) continue;
    const fs::path relative = fs::relative(entry.path(), dir.File("a"));
    const fs::path twin = fs::path(dir.File("b")) / relative;
    ASSERT_TRUE(fs::exists(twin)) << relative;
    EXPECT_EQ(test::ReadFileToString(entry.path()), test::ReadFileToString(twin)) << relative;
    ++num_files;
  }
  // 5 x (2 images + 1 scan) + rig.json + ground truth (3 model files,
  // rig.json, overlap.csv, synth.json).
  EXPECT_EQ(num_files, 5u * 3 + 1 + 6);
  // Another seed gives other images.
  options.world.seed = 4;
  WriteSynthDataset(options, dir.File("c"), nullptr);
  EXPECT_NE(test::ReadFileToString(dir.File("a/images/left/000000.png")),
            test::ReadFileToString(dir.File("c/images/left/000000.png")));
}

TEST(Synth, DatasetHasTheDocumentedLayoutAndTrueCalibration) {
  TempDir dir;
  SynthOptions options = SmallOptions(6, Trajectory::kCorridor, 5);
  options.lidar_perturbation_m = 0.05;
  options.lidar_perturbation_deg = 2.0;
  const SynthSummary summary = WriteSynthDataset(options, dir.File("d"), nullptr);
  EXPECT_EQ(summary.num_images, 12);
  for (const char* file : {"rig.json", "images/left/000005.png", "images/right/000000.png",
                           "lidar/000003.pcd", "ground_truth/cameras.txt",
                           "ground_truth/images.txt", "ground_truth/points3D.txt",
                           "ground_truth/rig.json", "ground_truth/overlap.csv"}) {
    EXPECT_TRUE(fs::exists(dir.File("d/") + file)) << file;
  }
  const SparseModel truth = ReadSparseModel(dir.File("d/ground_truth"));
  EXPECT_EQ(truth.images.size(), 12u);
  EXPECT_TRUE(truth.points3D.empty());
  const RigConfig true_rig = ReadRigConfig(dir.File("d/ground_truth/rig.json"));
  const RigConfig guess = ReadRigConfig(dir.File("d/rig.json"));
  // The right image's pose is the left's composed with the rig.
  std::map<std::string, Rigid3d> pose;
  for (const auto& [id, image] : truth.images) pose[image.name] = image.cam_from_world;
  const Rigid3d right_from_left = true_rig.cameras[1].cam_from_rig;
  EXPECT_NEAR(right_from_left.Inverse().translation.norm(), options.world.baseline, 1e-12);
  for (int s = 0; s < 6; ++s) {
    const std::string name = "00000" + std::to_string(s) + ".png";
    const Rigid3d expected = right_from_left * pose.at("left/" + name);
    EXPECT_LT((expected.ToParams() - pose.at("right/" + name).ToParams()).norm(), 1e-12);
  }
  // rig.json's extrinsic is the truth perturbed by exactly 5 cm and 2 degrees.
  EXPECT_NEAR((guess.lidar_from_rig->translation - true_rig.lidar_from_rig->translation).norm(),
              0.05, 1e-12);
  EXPECT_NEAR(RotationDistanceDeg(guess.lidar_from_rig->rotation, true_rig.lidar_from_rig->rotation),
              2.0, 1e-9);
}

// |depth of each LiDAR point in the camera - the rendered depth there|, for
// the points that fall inside one surface of the view (not on depth edges).
std::vector<double> DepthErrors(const PointCloud& scan, const Rigid3d& cam_from_lidar,
                                const Camera& camera, const RenderedView& view) {
  std::vector<double> errors;
  for (const Eigen::Vector3d& p : scan.points) {
    const Eigen::Vector3d in_cam = cam_from_lidar * p;
    if (in_cam.z() < 0.5) continue;
    const Eigen::Vector2d uv = camera.ImgFromCam(in_cam.hnormalized());
    // The four pixel centres around uv (centres at integer + 0.5).
    const double x = uv.x() - 0.5, y = uv.y() - 0.5;
    const int u0 = static_cast<int>(std::floor(x)), v0 = static_cast<int>(std::floor(y));
    if (u0 < 1 || v0 < 1 || u0 + 2 >= view.width || v0 + 2 >= view.height) continue;
    // Skip depth edges: the 4x4 neighbourhood must be one surface.
    float lo = 1e9f, hi = 0;
    for (int dv = -1; dv <= 2; ++dv) {
      for (int du = -1; du <= 2; ++du) {
        const float d = view.depth[static_cast<size_t>(v0 + dv) * view.width + u0 + du];
        lo = std::min(lo, d);
        hi = std::max(hi, d);
      }
    }
    if (lo <= 0 || hi - lo > 0.05f * hi) continue;
    // Inverse depth is linear in the image over a plane: interpolate it.
    auto inv_depth = [&](int du, int dv) {
      return 1.0 / view.depth[static_cast<size_t>(v0 + dv) * view.width + u0 + du];
    };
    const double fx = x - u0, fy = y - v0;
    const double inv = (1 - fy) * ((1 - fx) * inv_depth(0, 0) + fx * inv_depth(1, 0)) +
                       fy * ((1 - fx) * inv_depth(0, 1) + fx * inv_depth(1, 1));
    errors.push_back(std::abs(in_cam.z() - 1.0 / inv));
  }
  return errors;
}

// LiDAR points moved into a camera with the true poses land where the
// camera's rendered depth says the surface is.
TEST(Synth, LidarPointsAgreeWithRenderedDepth) {
  for (const Trajectory trajectory : {Trajectory::kLoop, Trajectory::kCorridor, Trajectory::kSparse}) {
    for (const uint32_t seed : {1u, 17u}) {
      WorldOptions options;
      options.num_stations = 30;  // loop and sparse differ from 30 stations on
      options.trajectory = trajectory;
      options.seed = seed;
      const World world = BuildWorld(options);
      const Camera camera = Resized(world.left_camera, 512, 384);
      const CameraRays rays(camera);
      const LidarOptions lidar;
      std::vector<double> errors, noiseless_errors;
      for (const int s : {0, 11, 29}) {
        const Station& station = world.stations[static_cast<size_t>(s)];
        const RenderedView view = RenderView(world.scene, rays, station.rig_from_world,
                                             RenderOptions(), 1);
        const Rigid3d lidar_from_world = world.lidar_from_rig * station.rig_from_world;
        const Rigid3d cam_from_lidar = world.lidar_from_rig.Inverse();
        for (const auto& [noise, out] : {std::pair(0.015, &errors), std::pair(0.0, &noiseless_errors)}) {
          LidarOptions with_noise = lidar;
          with_noise.range_noise = noise;
          const std::vector<double> e = DepthErrors(
              SimulateScan(world.scene, lidar_from_world, with_noise, 7 + s), cam_from_lidar,
              camera, view);
          out->insert(out->end(), e.begin(), e.end());
        }
      }
      ASSERT_GT(errors.size(), 2000u) << TrajectoryName(trajectory) << " seed " << seed;
      std::sort(errors.begin(), errors.end());
      const double median = errors[errors.size() / 2];
      const double p95 = errors[errors.size() * 95 / 100];
      // The range noise is 1.5 cm along the beam: |N(0, 1.5 cm)| has median
      // 1.0 cm and 95th percentile 2.9 cm; curved pillars add a little.
      EXPECT_LT(median, /*max_median_depth_error_m=*/0.013) << TrajectoryName(trajectory);
      EXPECT_LT(p95, /*max_p95_depth_error_m=*/0.035) << TrajectoryName(trajectory);
      // Without range noise the two renderings agree to well under a millimetre.
      std::sort(noiseless_errors.begin(), noiseless_errors.end());
      const double noiseless_p95 = noiseless_errors[noiseless_errors.size() * 95 / 100];
      EXPECT_LT(noiseless_p95, /*max_p95_depth_error_m=*/0.001) << TrajectoryName(trajectory);
      const std::string key = TrajectoryName(trajectory) + "_seed" + std::to_string(seed);
      RecordProperty(key + "_noiseless_p95_mm", std::to_string(1000 * noiseless_p95));
      RecordProperty(key + "_median_mm", std::to_string(1000 * median));
      RecordProperty(key + "_p95_mm", std::to_string(1000 * p95));
      RecordProperty(key + "_points", std::to_string(errors.size()));
    }
  }
}

TEST(Synth, TrajectoriesOverlapAsDesigned) {
  // Stations of the loop and corridor overlap their neighbours well; the
  // sparse trajectory much less.
  // A loop needs about 45 m of path around the smallest building (the
  // corners alone are quarter circles of the 4 m standoff), so small loops
  // get a wider spacing; these sizes keep the requested spacing.
  auto mean_neighbour_overlap = [](Trajectory trajectory, int num_stations) {
    TempDir dir;
    WriteSynthDataset(SmallOptions(num_stations, trajectory, 9), dir.File("d"), nullptr);
    std::ifstream in(dir.File("d/ground_truth/overlap.csv"));
    std::string line;
    std::getline(in, line);
    double sum = 0;
    int count = 0;
    while (std::getline(in, line)) {
      const int i = std::stoi(line.substr(0, 6)), j = std::stoi(line.substr(7, 6));
      if (j != i + 1) continue;
      const size_t comma = line.find(',', 14);
      sum += std::stod(line.substr(14, comma - 14));
      ++count;
    }
    EXPECT_EQ(count, num_stations - 1) << TrajectoryName(trajectory)
                                       << ": neighbours without overlap";
    return sum / std::max(1, count);
  };
  const double loop = mean_neighbour_overlap(Trajectory::kLoop, 48);
  const double corridor = mean_neighbour_overlap(Trajectory::kCorridor, 12);
  const double sparse = mean_neighbour_overlap(Trajectory::kSparse, 30);
  EXPECT_GT(corridor, 0.4);
  EXPECT_GT(loop, 0.25);
  EXPECT_LT(sparse, 0.8 * loop);
  EXPECT_GT(sparse, 0.05);
}

TEST(Synth, CorridorStationsLieOnALine) {
  WorldOptions options;
  options.num_stations = 30;
  options.trajectory = Trajectory::kCorridor;
  const World world = BuildWorld(options);
  for (const Station& s : world.stations) {
    const Eigen::Vector3d center = s.rig_from_world.Inverse().translation;
    EXPECT_LT(std::abs(center.y()), 0.16);  // jitter towards the wall only
    EXPECT_NEAR(center.z(), 1.5, 0.11);
  }
  EXPECT_NEAR(world.stations.back().rig_from_world.Inverse().translation.x(), 29.0, 0.2);
}

TEST(Synth, RepeatedSignsLookTheSameEverywhere) {
  WorldOptions options;
  options.num_stations = 40;
  const World world = BuildWorld(options);
  ASSERT_EQ(world.sign_stations.size(), 8u);  // 2 designs x 4 places
  // Every instance of design 0 shows the same colours at the same place
  // (under the same light: facades facing elsewhere are lit differently).
  std::vector<std::pair<int, Decal>> design0;
  for (size_t i = 0; i < world.scene.primitives().size(); ++i) {
    for (const Decal& d : world.scene.primitives()[i].decals) {
      if (d.design == 0) design0.push_back({static_cast<int>(i), d});
    }
  }
  ASSERT_EQ(design0.size(), 4u);
  for (const Eigen::Vector2d& local : {Eigen::Vector2d(0.3, 0.2), Eigen::Vector2d(0.9, 0.6)}) {
    Eigen::Vector3f first;
    for (size_t k = 0; k < design0.size(); ++k) {
      Hit hit;
      hit.primitive = design0[k].first;
      hit.uv = Eigen::Vector2d(design0[k].second.u0, design0[k].second.v0) + local;
      hit.normal = Eigen::Vector3d::UnitX();
      const Eigen::Vector3f color = world.scene.Shade(hit, 0.003);
      if (k == 0) first = color;
      EXPECT_LT((color - first).norm(), 1e-6f);
    }
  }
}

// With a height spread the signs' centres differ in height within
// 1.8 +- spread / 2 (repeated windows on different floors); without it they
// are all at 1.8 m, and nothing else in the world changes.
TEST(Synth, SignHeightsSpreadAsAsked) {
  for (const uint32_t seed : {1u, 9u}) {
    WorldOptions options;
    options.num_stations = 40;
    options.seed = seed;
    const World flat = BuildWorld(options);
    options.sign_height_spread = 0.8;
    const World spread = BuildWorld(options);
    std::vector<double> flat_heights, spread_heights;
    for (const World* world : {&flat, &spread}) {
      for (const Primitive& p : world->scene.primitives()) {
        for (const Decal& d : p.decals) {
          (world == &flat ? flat_heights : spread_heights).push_back(d.v0 + 0.5 * d.height);
        }
      }
    }
    ASSERT_EQ(flat_heights.size(), 8u);
    ASSERT_EQ(spread_heights.size(), 8u);
    double lo = 10, hi = -10;
    for (size_t k = 0; k < 8; ++k) {
      EXPECT_NEAR(flat_heights[k], 1.8, 1e-12);
      EXPECT_LE(std::abs(spread_heights[k] - 1.8), 0.4 + 1e-12);
      lo = std::min(lo, spread_heights[k]);
      hi = std::max(hi, spread_heights[k]);
    }
    EXPECT_GT(hi - lo, 0.3) << "seed " << seed;  // 8 draws over 0.8 m
    ASSERT_EQ(flat.stations.size(), spread.stations.size());
    for (size_t k = 0; k < flat.stations.size(); ++k) {
      EXPECT_EQ(flat.stations[k].rig_from_world.ToParams(),
                spread.stations[k].rig_from_world.ToParams());
    }
    EXPECT_EQ(flat.sign_stations, spread.sign_stations);
  }
  WorldOptions bad;
  bad.sign_height_spread = 1.5;
  std::string error;
  EXPECT_FALSE(bad.Check(&error));
  EXPECT_THAT(error, ::testing::HasSubstr("sign_height_spread"));
}

TEST(Synth, BadOptionsAreRejectedWithReasons) {
  auto reason = [](const SynthOptions& options) {
    std::string error;
    EXPECT_FALSE(options.Check(&error));
    return error;
  };
  SynthOptions options = SmallOptions(4, Trajectory::kLoop, 1);
  options.world.num_stations = 0;
  EXPECT_NE(reason(options).find("num_stations"), std::string::npos);
  options = SmallOptions(4, Trajectory::kLoop, 1);
  options.world.baseline = -0.3;
  EXPECT_NE(reason(options).find("baseline"), std::string::npos);
  options = SmallOptions(4, Trajectory::kLoop, 1);
  options.lidar.num_beams = 0;
  EXPECT_NE(reason(options).find("num_beams"), std::string::npos);
  EXPECT_THROW(TrajectoryFromName("spiral"), std::invalid_argument);
  // An output folder that cannot be created: under a regular file.
  TempDir dir;
  test::WriteStringToFile(dir.File("file"), "x");
  try {
    WriteSynthDataset(SmallOptions(2, Trajectory::kLoop, 1), dir.File("file/dataset"), nullptr);
    FAIL() << "wrote under a regular file";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(dir.File("file")), std::string::npos) << e.what();
  }
  // An existing, non-empty dataset is not replaced without overwrite.
  WriteSynthDataset(SmallOptions(2, Trajectory::kLoop, 1), dir.File("d"), nullptr);
  EXPECT_THROW(WriteSynthDataset(SmallOptions(2, Trajectory::kLoop, 1), dir.File("d"), nullptr),
               std::runtime_error);
  SynthOptions overwrite = SmallOptions(3, Trajectory::kLoop, 1);
  overwrite.overwrite = true;
  WriteSynthDataset(overwrite, dir.File("d"), nullptr);
  EXPECT_TRUE(fs::exists(dir.File("d/lidar/000002.pcd")));
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp-"), std::string::npos);
  }
}

}  // namespace
}  // namespace colmap_lidar::synth
