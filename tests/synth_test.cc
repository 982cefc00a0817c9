#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "colmap_ext/sparse_model.h"
#include "colmap_ext/rig_config.h"
#include "tests/test_support.h"
#include "datasets/synth/dataset.h"
#include "datasets/synth/render.h"
#include "datasets/synth/world.h"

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

// Every file below `a` has a byte-identical twin below `b`; the number of
// files compared.
size_t ExpectSameFiles(const std::string& a, const std::string& b) {
  size_t num_files = 0;
  for (const auto& entry : fs::recursive_directory_iterator(a)) {
    if (!entry.is_regular_file()) continue;
    const fs::path relative = fs::relative(entry.path(), a);
    const fs::path twin = fs::path(b) / relative;
    EXPECT_TRUE(fs::exists(twin)) << relative;
    if (!fs::exists(twin)) continue;
    EXPECT_EQ(test::ReadFileToString(entry.path()), test::ReadFileToString(twin)) << relative;
    ++num_files;
  }
  return num_files;
}

TEST(Synth, SameOptionsGiveByteIdenticalFiles) {
  TempDir dir;
  SynthOptions options = SmallOptions(5, Trajectory::kLoop, 3);
  options.num_threads = 1;
  WriteSynthDataset(options, dir.File("a"), nullptr);
  options.num_threads = 2;
  WriteSynthDataset(options, dir.File("b"), nullptr);
  const size_t num_files = ExpectSameFiles(dir.File("a"), dir.File("b"));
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
  for (const Trajectory trajectory : {Trajectory::kLoop, Trajectory::kCorridor, Trajectory::kSparse,
                                      Trajectory::kFacade}) {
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

// The share of a station's left-image pixels whose ray hits a panel (a
// decal), on a coarse grid of the image.
double PanelCoverage(const World& world, const Station& station, const CameraRays& rays) {
  const Rigid3d world_from_cam = station.rig_from_world.Inverse();
  const std::vector<int> near = world.scene.PrimitivesNear(world_from_cam.translation, 60);
  int on_panel = 0;
  for (const Eigen::Vector3d& ray : rays.rays) {
    Hit hit;
    if (world.scene.Intersect(world_from_cam.translation, world_from_cam.rotation * ray, 60,
                              &near, &hit) &&
        world.scene.DecalAt(hit) != nullptr) {
      ++on_panel;
    }
  }
  return static_cast<double>(on_panel) / static_cast<double>(rays.rays.size());
}

// The facade trajectory: four bare walls on a rectangle, the ground, nothing
// else; one grid of identical panels per wall at constant spacing; the
// cameras facing the walls, the panels filling most of every view.
TEST(Synth, FacadePanelsFillTheViewsOfABareRectangularBuilding) {
  // The benchmark's scenes (docs/BENCHMARKS.md, "Facade scenes"): 30
  // stations 3 m from the walls of a 7.9 x 5.2 m building, seeds 1 to 3.
  for (const uint32_t seed : {1u, 2u, 3u}) {
    const int num_stations = 30;
    const double standoff = 3.0;
    SCOPED_TRACE("seed " + std::to_string(seed));
    WorldOptions options;
    options.trajectory = Trajectory::kFacade;
    options.num_stations = num_stations;
    options.seed = seed;
    options.standoff = standoff;
    options.width = 800;
    options.height = 600;
    const World world = BuildWorld(options);
    EXPECT_GE(world.spacing, 1.5 - 1e-9);
    // Primitives: the four walls and the ground, all rectangles.
    const auto& primitives = world.scene.primitives();
    ASSERT_EQ(primitives.size(), 5u);
    ASSERT_EQ(world.walls.size(), 4u);
    for (const Primitive& p : primitives) EXPECT_EQ(p.kind, Primitive::Kind::kRectangle);
    const Rectangle& ground = primitives[4].rectangle;
    EXPECT_NEAR(std::abs(primitives[4].rectangle_normal.z()), 1.0, 1e-12);
    EXPECT_NEAR(ground.origin.z(), 0, 1e-12);
    EXPECT_TRUE(primitives[4].decals.empty());
    // The walls: vertical, 8 m high, each ending where the next begins at a
    // right angle, opposite walls of equal length: a rectangle.
    std::vector<double> lengths;
    for (size_t k = 0; k < 4; ++k) {
      const Rectangle& r = primitives[static_cast<size_t>(world.walls[k])].rectangle;
      const Rectangle& next = primitives[static_cast<size_t>(world.walls[(k + 1) % 4])].rectangle;
      EXPECT_NEAR(r.axis_v.z(), 1.0, 1e-12);
      EXPECT_NEAR(r.origin.z(), 0, 1e-12);
      EXPECT_NEAR(r.size_v, 8.0, 1e-12);
      // Walls run clockwise: wall k + 1 ends where wall k starts.
      EXPECT_LT((next.origin + next.size_u * next.axis_u - r.origin).norm(), 1e-9);
      EXPECT_NEAR(r.axis_u.dot(next.axis_u), 0, 1e-12);
      lengths.push_back(r.size_u);
    }
    EXPECT_NEAR(lengths[0], lengths[2], 1e-9);
    EXPECT_NEAR(lengths[1], lengths[3], 1e-9);
    EXPECT_GE(std::min(lengths[0], lengths[1]), 4.0 - 1e-9);  // at least 6 x 4 m
    // Panels: one design, one size, rows at 0.1, 1.45, ..., 6.85 m,
    // centres 1.5 m apart along every row, inside the wall.
    for (const int wall : world.walls) {
      const Primitive& p = primitives[static_cast<size_t>(wall)];
      std::map<double, std::vector<double>> rows;  // v0 -> u0s
      for (const Decal& d : p.decals) {
        EXPECT_EQ(d.design, 0u);
        EXPECT_EQ(d.width, kPanelWidth);
        EXPECT_EQ(d.height, kPanelHeight);
        EXPECT_GE(d.u0, 0.15 - 1e-9);
        EXPECT_LE(d.u0 + d.width, p.rectangle.size_u - 0.15 + 1e-9);
        rows[d.v0].push_back(d.u0);
      }
      ASSERT_EQ(rows.size(), 6u);
      double v_expected = kPanelFirstRow;
      for (const auto& [v0, u0s] : rows) {
        EXPECT_NEAR(v0, v_expected, 1e-9);
        v_expected += kPanelRowPitch;
        EXPECT_EQ(u0s, rows.begin()->second);  // the same columns in every row
        ASSERT_GE(u0s.size(), 2u);
        for (size_t c = 1; c < u0s.size(); ++c) EXPECT_NEAR(u0s[c] - u0s[c - 1], 1.5, 1e-9);
      }
    }
    // The stations walk the loop at the standoff from the footprint (a
    // rectangle centred at the origin), each camera facing the nearest point
    // of the footprint to within its jitter (yaw 4, pitch 8 degrees).
    const double half_x = 0.5 * std::max(lengths[0], lengths[1]);
    const double half_y = 0.5 * std::min(lengths[0], lengths[1]);
    for (const Station& station : world.stations) {
      const Rigid3d world_from_cam = station.rig_from_world.Inverse();
      const Eigen::Vector3d& c = world_from_cam.translation;
      const Eigen::Vector2d nearest(std::clamp(c.x(), -half_x, half_x),
                                    std::clamp(c.y(), -half_y, half_y));
      const Eigen::Vector2d to_building = nearest - c.head<2>();
      EXPECT_NEAR(to_building.norm(), standoff, 0.16) << station.name;
      const Eigen::Vector3d forward = world_from_cam.rotation * Eigen::Vector3d::UnitZ();
      EXPECT_GT(forward.head<2>().normalized().dot(to_building.normalized()),
                std::cos(4.5 * M_PI / 180))
          << station.name;
      EXPECT_LT(std::abs(forward.z()), std::sin(8.5 * M_PI / 180)) << station.name;
    }
    // Panel coverage of the left views (an 80 x 60 grid of the 800 x 600
    // image): at least half on average and for most stations.
    const CameraRays rays(Resized(world.left_camera, 80, 60));
    double sum = 0, lowest = 1;
    int at_least_half = 0;
    for (const Station& station : world.stations) {
      const double coverage = PanelCoverage(world, station, rays);
        sum += coverage;
      lowest = std::min(lowest, coverage);
      if (coverage >= 0.5) ++at_least_half;
    }
    const double mean = sum / world.stations.size();
    EXPECT_GE(mean, /*min_mean_panel_coverage=*/0.5);
    std::cout << "facade seed " << seed << ", " << num_stations << " stations, standoff " << standoff << ": mean panel coverage "
              << mean << ", lowest " << lowest << ", " << at_least_half << " at least half\n";
    // The stations facing a wall see 0.7 to 0.85 panels; those on the
    // corners' arcs see the ground and the sky beside the building too.
    EXPECT_GE(at_least_half, /*two thirds of the stations*/ 20);
    EXPECT_GT(lowest, 0.2);
    const std::string key = "seed" + std::to_string(seed) + "_n" + std::to_string(num_stations);
    RecordProperty(key + "_mean_panel_coverage", std::to_string(mean));
    RecordProperty(key + "_lowest_panel_coverage", std::to_string(lowest));
    RecordProperty(key + "_stations_at_least_half", std::to_string(at_least_half));
  }
}

// A shift along a wall by the panel spacing leaves the panels where they
// were: the panel coverage of a view and the panels' pixels are unchanged
// (only the texture between panels differs).
TEST(Synth, FacadeShiftByThePanelSpacingLooksTheSameOnThePanels) {
  WorldOptions options;
  options.trajectory = Trajectory::kFacade;
  options.num_stations = 30;
  options.standoff = 3;
  const World world = BuildWorld(options);
  const Primitive& wall = world.scene.primitives()[static_cast<size_t>(world.walls[0])];
  const Decal& first = wall.decals.front();
  int same = 0, compared = 0, panel_points = 0, panel_equal = 0;
  // Points off the panels' edges (0.1 + 1.35 k and 1.25 + 1.35 k up, 0 and
  // 1.3 m along), where rounding could put the two on either side.
  for (double u = 0.025; u < 1.5; u += 0.05) {
    for (double v = 0.025; v < 2.7; v += 0.05) {
      Hit a, b;
      a.primitive = b.primitive = world.walls[0];
      a.uv = Eigen::Vector2d(first.u0 + u, v);
      b.uv = Eigen::Vector2d(first.u0 + u + 1.5, v);
      a.normal = b.normal = wall.rectangle_normal;
      const bool on_panel = world.scene.DecalAt(a) != nullptr;
      EXPECT_EQ(on_panel, world.scene.DecalAt(b) != nullptr);
      const bool equal = (world.scene.Shade(a, 0.005) - world.scene.Shade(b, 0.005)).norm() < 1e-6f;
      if (on_panel) {
        ++panel_points;
        if (equal) ++panel_equal;
      } else {
        ++compared;
        if (equal) ++same;
      }
    }
  }
  // On the panels the colours agree.
  ASSERT_GT(panel_points, 500);
  EXPECT_EQ(panel_equal, panel_points);
  // Between the panels the wall's own texture differs under the shift.
  ASSERT_GT(compared, 200);
  EXPECT_LT(same, compared / 4);
  std::cout << "shift by the panel spacing: " << panel_equal << " of " << panel_points
            << " panel points and " << same << " of " << compared
            << " wall points keep their colour\n";
}

TEST(Synth, FacadeDatasetIsDeterministicAndLeavesTheOtherTrajectoriesAlone) {
  TempDir dir;
  SynthOptions options = SmallOptions(4, Trajectory::kFacade, 2);
  options.num_threads = 1;
  WriteSynthDataset(options, dir.File("a"), nullptr);
  options.num_threads = 2;
  WriteSynthDataset(options, dir.File("b"), nullptr);
  const size_t num_files = ExpectSameFiles(dir.File("a"), dir.File("b"));
  EXPECT_EQ(num_files, 4u * 3 + 1 + 6);
  EXPECT_THAT(test::ReadFileToString(dir.File("a/ground_truth/synth.json")),
              ::testing::HasSubstr("\"panel_spacing_m\": 1.5"));
  // The panel options do not reach the other trajectories.
  for (const Trajectory trajectory : {Trajectory::kLoop, Trajectory::kCorridor, Trajectory::kSparse}) {
    WorldOptions plain;
    plain.trajectory = trajectory;
    plain.num_stations = 30;
    WorldOptions panels = plain;
    panels.panel_spacing = 2.5;
    panels.panel_designs = 3;
    const World a = BuildWorld(plain), b = BuildWorld(panels);
    ASSERT_EQ(a.scene.primitives().size(), b.scene.primitives().size());
    for (size_t k = 0; k < a.scene.primitives().size(); ++k) {
      EXPECT_EQ(a.scene.primitives()[k].texture_seed, b.scene.primitives()[k].texture_seed);
      EXPECT_EQ(a.scene.primitives()[k].bound_center, b.scene.primitives()[k].bound_center);
      EXPECT_EQ(a.scene.primitives()[k].decals.size(), b.scene.primitives()[k].decals.size());
    }
    for (size_t k = 0; k < a.stations.size(); ++k) {
      EXPECT_EQ(a.stations[k].rig_from_world.ToParams(), b.stations[k].rig_from_world.ToParams());
    }
  }
  EXPECT_EQ(TrajectoryFromName("facade"), Trajectory::kFacade);
  EXPECT_EQ(TrajectoryName(Trajectory::kFacade), "facade");
  WorldOptions bad;
  bad.trajectory = Trajectory::kFacade;
  bad.panel_spacing = 1.0;  // panels would overlap
  std::string error;
  EXPECT_FALSE(bad.Check(&error));
  EXPECT_THAT(error, ::testing::HasSubstr("panel_spacing"));
  bad.panel_spacing = 0;
  bad.panel_designs = 0;
  EXPECT_FALSE(bad.Check(&error));
  EXPECT_THAT(error, ::testing::HasSubstr("panel_designs"));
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
