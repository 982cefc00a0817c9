// The merged cloud coloured from the images, on generated datasets whose
// surface texture is known: a point an image sees must take the colour of
// the texture it lies on (the surface the LiDAR beam hit).
#include "sfm/cloud_colors.h"

#include <algorithm>
#include <iostream>
#include <sstream>
#include <tuple>

#include <gtest/gtest.h>

#include "datasets/synth/dataset.h"
#include "datasets/synth/world.h"
#include "lidar/scan_io.h"
#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

struct ColoredScene {
  synth::World world;
  PointCloud cloud;                 // every scan, world frame
  std::vector<Eigen::Vector3d> origin;  // of the scan each point is from
  std::vector<ColoringStation> stations;
  CloudColoringStats stats;
  std::vector<std::pair<int, int>> colored_by;
};

// A generated dataset of `n` stations, its scans merged at the true poses
// and coloured from its images with the cameras at the true poses moved by
// `camera_shift` (world frame).
ColoredScene ColorGeneratedScene(const test::TempDir& dir, synth::Trajectory trajectory,
                                 uint32_t seed, int n, double range_noise,
                                 const Eigen::Vector3d& camera_shift = Eigen::Vector3d::Zero()) {
  synth::SynthOptions options;
  options.world.trajectory = trajectory;
  options.world.seed = seed;
  options.world.num_stations = n;
  options.world.width = 480;
  options.world.height = 360;
  options.lidar.num_motor_steps = 12;
  options.lidar.range_noise = range_noise;
  options.num_threads = 2;
  const std::string dataset = dir.File("dataset");
  std::ostringstream log;
  synth::WriteSynthDataset(options, dataset, &log);
  ColoredScene scene;
  scene.world = synth::BuildWorld(options.world);
  const synth::World& w = scene.world;
  for (const synth::Station& s : w.stations) {
    ColoringStation station;
    const Rigid3d left = s.rig_from_world;
    Rigid3d shifted_left = left;
    shifted_left.translation -= left.rotation * camera_shift;
    station.center = left.Inverse().translation;
    station.views.push_back({"left/" + s.name + ".png", w.left_camera, shifted_left});
    station.views.push_back({"right/" + s.name + ".png", w.right_camera,
                             w.right_from_left * shifted_left});
    station.scan_path = dataset + "/lidar/" + s.name + ".pcd";
    station.world_from_lidar = (w.lidar_from_rig * left).Inverse();
    const PointCloud scan = ReadScan(station.scan_path);
    for (size_t k = 0; k < scan.points.size(); ++k) {
      scene.cloud.points.push_back(station.world_from_lidar * scan.points[k]);
      scene.cloud.intensities.push_back(scan.intensities[k]);
      scene.origin.push_back(station.world_from_lidar.translation);
    }
    scene.stations.push_back(std::move(station));
  }
  CloudColoringOptions coloring;
  coloring.num_threads = 2;
  ImageColors images(dataset + "/images", log);
  scene.stats = ColorCloudFromImages(scene.stations, coloring, &images, &scene.cloud, log,
                                     &scene.colored_by);
  return scene;
}

// The share of the seen points whose colour is within `tolerance` grey
// levels (every channel) of the texture where the beam hit, as the camera
// that gave the colour saw it (the texture filtered for its pixel's
// footprint, anywhere within one footprint of the hit: the image resolves
// the surface to a pixel). A seen point whose beam finds no surface counts
// as wrong.
double ShareWithTheTextureColor(const ColoredScene& scene, int tolerance) {
  const synth::World& w = scene.world;
  size_t seen = 0, right = 0;
  for (size_t i = 0; i < scene.cloud.size(); ++i) {
    if (!scene.cloud.seen[i]) continue;
    ++seen;
    const Eigen::Vector3d& p = scene.cloud.points[i];
    const Eigen::Vector3d direction = (p - scene.origin[i]).normalized();
    synth::Hit hit;
    if (!w.scene.Intersect(scene.origin[i], direction, (p - scene.origin[i]).norm() + 0.2,
                           nullptr, &hit)) {
      continue;
    }
    // The footprint of a pixel of the camera that gave the colour, as the
    // renderer filters the texture (wider on surfaces seen at a slant).
    const auto [station, view_index] = scene.colored_by[i];
    const ColoringView& colored_from =
        scene.stations.at(static_cast<size_t>(station)).views.at(static_cast<size_t>(view_index));
    const Eigen::Vector3d camera_center = colored_from.cam_from_world.Inverse().translation;
    const Eigen::Vector3d view = p - camera_center;
    const double cos_incidence = std::max(0.2, std::abs(hit.normal.dot(view.normalized())));
    const double footprint = view.norm() / w.left_camera.MeanFocalLength() / cos_incidence;
    const Rgb& c = scene.cloud.colors[i];
    bool close = false;
    for (int du = -1; du <= 1 && !close; ++du) {
      for (int dv = -1; dv <= 1 && !close; ++dv) {
        synth::Hit near = hit;
        near.uv += footprint * Eigen::Vector2d(du, dv);
        const Eigen::Vector3f texture = 255.0f * w.scene.Shade(near, footprint);
        close = true;
        for (int k = 0; k < 3; ++k) close = close && std::abs(texture[k] - c[k]) <= tolerance;
      }
    }
    right += close ? 1 : 0;
  }
  return seen == 0 ? 0.0 : static_cast<double>(right) / static_cast<double>(seen);
}

// At least 95% of the points an image sees get the colour of the surface
// they lie on, on a corridor, a loop and a facade of identical panels, with
// and without range noise (measured: 98.0, 97.3 and 96.9%); the
// points no image sees (behind the cameras, out of their fields of view)
// keep their intensity as grey and seen = 0.
TEST(CloudColors, PointsTheImagesSeeTakeTheColourOfTheirSurface) {
  for (const auto& [trajectory, seed, n, noise] :
       std::vector<std::tuple<synth::Trajectory, uint32_t, int, double>>{
           {synth::Trajectory::kCorridor, 3, 5, 0.015},
           {synth::Trajectory::kLoop, 8, 6, 0.0},
           {synth::Trajectory::kFacade, 5, 4, 0.03}}) {
    SCOPED_TRACE(synth::TrajectoryName(trajectory) + " seed " + std::to_string(seed));
    test::TempDir dir;
    const ColoredScene scene = ColorGeneratedScene(dir, trajectory, seed, n, noise);
    ASSERT_TRUE(scene.cloud.has_colors());
    const double seen_share =
        static_cast<double>(scene.stats.num_seen) / static_cast<double>(scene.stats.num_points);
    const double right = ShareWithTheTextureColor(scene, 24);
    std::cout << "seen " << scene.stats.num_seen << " of " << scene.stats.num_points
              << ", texture colour " << right << "\n";
    // Cameras of 45 degrees see a part of a scan that covers the sphere.
    EXPECT_GT(seen_share, 0.05);
    EXPECT_LT(seen_share, 0.8);
    EXPECT_GE(right, 0.95);
    for (size_t i = 0; i < scene.cloud.size(); ++i) {
      if (scene.cloud.seen[i]) continue;
      const Rgb& c = scene.cloud.colors[i];
      ASSERT_TRUE(c[0] == c[1] && c[1] == c[2]) << i;
    }
  }
}

// The check can fail: with the cameras 0.2 m off their poses the colours
// come from the wrong places and most do not match.
TEST(CloudColors, CamerasOffTheirPosesGiveTheWrongColours) {
  test::TempDir dir;
  const ColoredScene scene = ColorGeneratedScene(dir, synth::Trajectory::kCorridor, 3, 5, 0.015,
                                                 Eigen::Vector3d(0.2, 0.1, 0));
  const double right = ShareWithTheTextureColor(scene, 24);
  std::cout << "texture colour with the cameras moved: " << right << "\n";
  EXPECT_LT(right, 0.8);
}

}  // namespace
}  // namespace colmap_lidar
