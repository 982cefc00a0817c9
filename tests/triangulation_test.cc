// RANSAC triangulation of tracks (sfm/triangulation.h) on known
// points and cameras, and track building from verified matches.
#include "sfm/triangulation.h"

#include <random>

#include <gtest/gtest.h>

#include "base/rays.h"

namespace colmap_lidar {
namespace {

TEST(BuildTracks, ChainsInlierMatchesAndSkipsDegeneratePairs) {
  auto row = [](uint32_t i1, uint32_t i2, int config, FeatureMatches matches) {
    TwoViewGeometryRow r;
    r.image_id1 = i1;
    r.image_id2 = i2;
    r.pair_id = ImagePairToPairId(i1, i2);
    r.geometry.config = config;
    r.geometry.inlier_matches = std::move(matches);
    return r;
  };
  const std::vector<TwoViewGeometryRow> rows = {
      row(1, 2, 2, {{0, 0}, {4, 9}}), row(2, 3, 2, {{0, 5}}), row(4, 5, 3, {{1, 1}}),
      row(1, 3, 1, {{7, 7}}),  // DEGENERATE: ignored
      row(3, 4, 2, {})};
  const auto all = BuildTracks(rows, {}, 2);
  ASSERT_EQ(all.size(), 3u);
  EXPECT_EQ(all[0], (std::vector<TrackElement>{{1, 0}, {2, 0}, {3, 5}}));
  EXPECT_EQ(all[1], (std::vector<TrackElement>{{1, 4}, {2, 9}}));
  EXPECT_EQ(all[2], (std::vector<TrackElement>{{4, 1}, {5, 1}}));
  EXPECT_EQ(BuildTracks(rows, {}, 3).size(), 1u);
  // Only images 1 and 2.
  const auto some = BuildTracks(rows, {1, 2}, 2);
  ASSERT_EQ(some.size(), 2u);
  EXPECT_EQ(some[0], (std::vector<TrackElement>{{1, 0}, {2, 0}}));
}

struct Scene {
  std::vector<Camera> cameras;
  std::vector<TriangulationView> views;
};

// Eight cameras on an arc 6 m from the origin, looking at it, alternately
// PINHOLE and OPENCV.
Scene MakeScene() {
  Scene s;
  s.cameras.resize(2);
  s.cameras[0].model_id = CameraModelId::kPinhole;
  s.cameras[0].width = 1024;
  s.cameras[0].height = 768;
  s.cameras[0].params = {800, 810, 512, 384};
  s.cameras[1].model_id = CameraModelId::kOpenCV;
  s.cameras[1].width = 1024;
  s.cameras[1].height = 768;
  s.cameras[1].params = {900, 900, 500, 390, -0.05, 0.01, 1e-3, -5e-4};
  for (int k = 0; k < 8; ++k) {
    const double angle = (k - 3.5) * 0.12;
    const Eigen::Vector3d center(6 * std::sin(angle), 0.2 * (k % 3), -6 * std::cos(angle));
    const Eigen::Vector3d forward = -center.normalized();
    const Eigen::Vector3d right = Eigen::Vector3d::UnitY().cross(forward).normalized();
    const Eigen::Vector3d down = forward.cross(right);
    Eigen::Matrix3d world_from_cam;
    world_from_cam << right, down, forward;
    s.views.push_back({&s.cameras[static_cast<size_t>(k % 2)],
                       Rigid3d(Eigen::Quaterniond(world_from_cam), center).Inverse()});
  }
  return s;
}

// Points seen by all eight cameras with 0.5 px noise, two of the eight
// observations replaced by wrong pixels: the point comes back within a few
// centimetres, the wrong observations are left out, over many points and seeds.
TEST(TriangulateTrack, RejectsWrongObservationsAndRecoversThePoint) {
  Scene s = MakeScene();
  for (const uint64_t seed : {1u, 2u, 3u}) {
    std::mt19937 rng(static_cast<uint32_t>(seed));
    std::normal_distribution<double> noise(0, 0.5);
    std::uniform_real_distribution<double> u(-1, 1);
    TriangulationOptions options;
    options.random_seed = seed;
    int recovered = 0;
    for (int n = 0; n < 100; ++n) {
      const Eigen::Vector3d point(1.5 * u(rng), 1.0 * u(rng), 1.0 * u(rng));
      std::vector<TrackObservation> track;
      for (size_t v = 0; v < s.views.size(); ++v) {
        const Eigen::Vector3d p = s.views[v].cam_from_world * point;
        const Eigen::Vector2d pixel = s.views[v].camera->ImgFromCam(p.head<2>() / p.z());
        track.push_back({v, pixel + Eigen::Vector2d(noise(rng), noise(rng))});
      }
      track[2].pixel += Eigen::Vector2d(40, -25);
      track[5].pixel += Eigen::Vector2d(-60, 10);
      const auto result = TriangulateTrack(s.views, track, options, static_cast<uint64_t>(n));
      ASSERT_TRUE(result.has_value());
      EXPECT_LT((result->point_in_world - point).norm(), 0.03);  // 0.5 px at 5 to 7 m
      EXPECT_EQ(result->inliers, (std::vector<size_t>{0, 1, 3, 4, 6, 7}));
      EXPECT_LT(result->mean_error_px, 1.5);
      ++recovered;
    }
    EXPECT_EQ(recovered, 100);
  }
}

// Two observations in the same image count once; too few views, rays too
// parallel, or a point behind the cameras give no point.
TEST(TriangulateTrack, RefusesWhatCannotBeTriangulated) {
  Scene s = MakeScene();
  const Eigen::Vector3d point(0.3, -0.2, 0.5);
  auto observe = [&](size_t v) {
    const Eigen::Vector3d p = s.views[v].cam_from_world * point;
    return TrackObservation{v, s.views[v].camera->ImgFromCam(p.head<2>() / p.z())};
  };
  TriangulationOptions options;
  // Views 0 and 1 only, view 0 twice: 2 images < 3.
  EXPECT_FALSE(TriangulateTrack(s.views, {observe(0), observe(0), observe(1)}, options, 0));
  // With view 7 too: 3 images.
  const auto three = TriangulateTrack(s.views, {observe(0), observe(0), observe(1), observe(7)},
                                      options, 0);
  ASSERT_TRUE(three.has_value());
  EXPECT_EQ(three->inliers.size(), 3u);
  EXPECT_LT((three->point_in_world - point).norm(), 1e-6);
  // A 30 degree minimum angle: the arc spans less between these views.
  options.min_triangulation_angle_deg = 30;
  EXPECT_FALSE(TriangulateTrack(s.views, {observe(0), observe(1), observe(2)}, options, 0));
  // A point behind every camera (mirrored through each camera centre).
  options = TriangulationOptions();
  std::vector<TrackObservation> behind;
  for (size_t v = 0; v < 4; ++v) {
    const Eigen::Vector3d p = s.views[v].cam_from_world * point;
    behind.push_back({v, s.views[v].camera->ImgFromCam(p.head<2>() / p.z())});
  }
  // Views 4..7 see the point; flip them to views on the far side by giving
  // pixels of a point 20 m behind the arc.
  const Eigen::Vector3d far_behind(0, 0, -40);
  std::vector<TrackObservation> back;
  for (size_t v = 0; v < 4; ++v) {
    const Eigen::Vector3d p = s.views[v].cam_from_world * far_behind;
    back.push_back({v, s.views[v].camera->ImgFromCam(-p.head<2>() / p.z())});
  }
  EXPECT_FALSE(TriangulateTrack(s.views, back, options, 0));
  options.min_num_views = 1;
  std::string error;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_THROW(TriangulateTrack(s.views, behind, options, 0), std::invalid_argument);
}

}  // namespace
}  // namespace colmap_lidar

namespace colmap_lidar {
namespace {

// A car's stereo pair (0.54 m apart) driving 1.5 m a station towards points
// 140 to 200 m ahead near the focus of expansion, one observation of each
// track wrong: the rays of the far views are nearly parallel, and the
// refinement of a hypothesis the wrong observation offers used to run along
// them as far as infinity (1e13 m away in KITTI 02), where every ray
// reprojects within the threshold, and be kept. Such a point stopped the
// joint adjustment: it dominates Ceres's relative step size, which then
// reads as converged after one step. No point may come out beyond the
// scene, and whatever comes out has inliers that meet at the minimum angle.
TEST(TriangulateTrack, AFarPointAheadOfADrivingCarIsNeverPushedToInfinity) {
  Camera camera;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = 1241;
  camera.height = 376;
  camera.params = {718.9, 718.9, 607.2, 185.2};
  std::vector<TriangulationView> views;
  for (int station = 0; station < 10; ++station) {
    for (const double x : {0.0, 0.54}) {
      views.push_back({&camera, Rigid3d(Eigen::Quaterniond::Identity(),
                                        -Eigen::Vector3d(x, 0, 1.5 * station))});
    }
  }
  int returned = 0, beyond = 0;
  for (const uint64_t seed : {1u, 2u, 3u}) {
    std::mt19937 rng(static_cast<uint32_t>(seed));
    std::normal_distribution<double> noise(0, 0.5);
    std::uniform_real_distribution<double> u(-1, 1);
    std::uniform_int_distribution<size_t> which(0, views.size() - 1);
    TriangulationOptions options;
    options.random_seed = seed;
    for (int n = 0; n < 300; ++n) {
      const Eigen::Vector3d point(4 * u(rng), 1 * u(rng), 170 + 30 * u(rng));
      std::vector<TrackObservation> track;
      for (size_t v = 0; v < views.size(); ++v) {
        const Eigen::Vector3d p = views[v].cam_from_world * point;
        track.push_back({v, camera.ImgFromCam(p.head<2>() / p.z()) +
                                Eigen::Vector2d(noise(rng), noise(rng))});
      }
      // One wrong observation: a pixel up to 60 px off across, 10 px up or down.
      const size_t wrong = which(rng);
      track[wrong].pixel += Eigen::Vector2d(40 * u(rng) + (u(rng) > 0 ? 20 : -20), 10 * u(rng));
      const auto result = TriangulateTrack(views, track, options, static_cast<uint64_t>(n));
      if (!result) continue;
      ++returned;
      std::vector<Eigen::Vector3d> centers;
      for (size_t k : result->inliers) {
        centers.push_back(views[track[k].view].cam_from_world.Inverse().translation);
      }
      if (result->point_in_world.norm() > 250 ||
          LargestAngleAtPointDeg(result->point_in_world, centers) < 1.0) {
        ++beyond;
      }
    }
  }
  EXPECT_GT(returned, 0);  // the threshold's depth ambiguity near the focus of expansion
  EXPECT_EQ(beyond, 0);
}

}  // namespace
}  // namespace colmap_lidar
