// The image check (sfm/image_consistency.h) on a hand-built facade: a flat
// wall over flat ground, identical panels every `period` metres along it
// and unique texture between them, seen by a stereo pair from stations one
// metre apart. Keypoints are the projections of the wall's features (some
// lost per image, plus detections of no feature), descriptors those of the
// features with noise; scans sample the wall and the ground. A motion shifted
// by the panels' period keeps the wall and the ground on themselves, so the
// grid check passes it; only the panels' keypoints find their match there.
#include "sfm/image_consistency.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "colmap_ext/database.h"
#include "lidar/occupancy_grid.h"
#include "sfm/pair_validation.h"
#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

struct WallFeature {
  Eigen::Vector3d point_in_world;
  std::array<uint8_t, 128> descriptor;
};

std::array<uint8_t, 128> RandomDescriptor(std::mt19937& rng) {
  std::uniform_int_distribution<int> value(0, 60);
  std::array<uint8_t, 128> d{};
  for (uint8_t& v : d) v = static_cast<uint8_t>(value(rng));
  return d;
}

// World: the left camera of station 0 at the origin looking along +z (x
// right, y down); the wall is the plane z = 4, the ground y = 1.5. Station k
// stands at x = k * spacing, same orientation.
struct Facade {
  double period = 1.5;       // panels' spacing, metres
  double panel_width = 1.0;  // metres
  std::vector<WallFeature> features;
  StereoRig rig;
  Rigid3d lidar_from_rig;
  double spacing = 1.0;
  int num_stations = 4;
  // Per station (where given): its x along the wall and how far it stands
  // back from the others (metres), instead of k * spacing and 0.
  std::vector<std::pair<double, double>> placements;

  Rigid3d RigFromWorld(int k) const {
    if (static_cast<size_t>(k) < placements.size()) {
      const auto [x, back] = placements[static_cast<size_t>(k)];
      return Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-x, 0, back));
    }
    return Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-k * spacing, 0, 0));
  }
  Rigid3d Motion(int i, int j) const { return RigFromWorld(j) * RigFromWorld(i).Inverse(); }
};

// period_m: the panels' spacing; 0: random in [1.3, 1.7]. panel_features:
// the features of one panel.
Facade BuildFacade(uint32_t seed, double period_m = 0, int panel_features = 90) {
  Facade f;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  f.period = 1.3 + 0.4 * unit(rng);
  if (period_m > 0) f.period = period_m;
  f.panel_width = 0.65 * f.period;
  // Panels: one template of features in [0, panel_width] x [-1.6, 0.8],
  // repeated along the wall.
  std::vector<WallFeature> panel;
  for (int k = 0; k < panel_features; ++k) {
    panel.push_back({Eigen::Vector3d(f.panel_width * unit(rng), -1.6 + 2.4 * unit(rng), 4.0),
                     RandomDescriptor(rng)});
  }
  for (int n = -8; n < 16; ++n) {
    for (const WallFeature& p : panel) {
      WallFeature w = p;
      w.point_in_world.x() += n * f.period;
      f.features.push_back(w);
    }
  }
  // Unique texture everywhere off the panels.
  for (int k = 0; k < 5000; ++k) {
    const Eigen::Vector3d p(-10 + 30 * unit(rng), -2.5 + 3.8 * unit(rng), 4.0);
    const double u = p.x() - std::floor(p.x() / f.period) * f.period;
    if (u < f.panel_width && p.y() > -1.6 && p.y() < 0.8) continue;
    f.features.push_back({p, RandomDescriptor(rng)});
  }
  for (Camera* camera : {&f.rig.left, &f.rig.right}) {
    *camera = Camera::FromFocalLength(CameraModelId::kPinhole, 700, 800, 600);
  }
  f.rig.right_from_left = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.3, 0, 0));
  // LiDAR: x forward, y left, z up, 0.2 m above the left camera.
  Eigen::Matrix3d lidar_from_cam;
  lidar_from_cam << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  const Eigen::Quaterniond rotation(lidar_from_cam);
  f.lidar_from_rig = Rigid3d(rotation, -(rotation * Eigen::Vector3d(0.15, -0.2, 0)));
  return f;
}

// The view of camera `c` of station k: keypoints of the visible features
// (a third lost), their descriptors with noise, and spurious detections.
ImageFeatures ViewFeatures(const Facade& f, int k, int c, std::mt19937& rng) {
  const Camera& camera = c == 0 ? f.rig.left : f.rig.right;
  const Rigid3d cam_from_world =
      (c == 0 ? Rigid3d() : f.rig.right_from_left) * f.RigFromWorld(k);
  std::uniform_real_distribution<double> unit(0, 1);
  std::normal_distribution<double> pixel_noise(0, 0.3);
  std::uniform_int_distribution<int> descriptor_noise(-4, 4);
  ImageFeatures features;
  auto add = [&](const Eigen::Vector2d& xy, const std::array<uint8_t, 128>& d) {
    features.keypoints.emplace_back(static_cast<float>(xy.x()), static_cast<float>(xy.y()));
    double sq = 0;
    for (uint8_t v : d) {
      const int noisy = std::clamp(static_cast<int>(v) + descriptor_noise(rng), 0, 255);
      features.descriptors.push_back(static_cast<uint8_t>(noisy));
      sq += noisy * noisy;
    }
    features.inverse_norms.push_back(static_cast<float>(1.0 / std::sqrt(sq)));
  };
  for (const WallFeature& w : f.features) {
    const Eigen::Vector3d p = cam_from_world * w.point_in_world;
    const Eigen::Vector2d xy = camera.ImgFromCam(p.hnormalized()) +
                               Eigen::Vector2d(pixel_noise(rng), pixel_noise(rng));
    if (p.z() <= 0 || xy.x() < 0 || xy.y() < 0 || xy.x() >= 800 || xy.y() >= 600) continue;
    if (unit(rng) < 0.33) continue;
    add(xy, w.descriptor);
  }
  for (int s = 0; s < 40; ++s) add({800 * unit(rng), 600 * unit(rng)}, RandomDescriptor(rng));
  features.BuildBuckets(800, 600);
  return features;
}

// The wall and the ground around station k in its LiDAR frame, every 3 cm.
std::vector<Eigen::Vector3d> Scan(const Facade& f, int k) {
  const Rigid3d lidar_from_world = f.lidar_from_rig * f.RigFromWorld(k);
  std::vector<Eigen::Vector3d> points;
  const double x0 = -(f.RigFromWorld(k).translation.x());
  for (double x = x0 - 10; x < x0 + 10; x += 0.03) {
    for (double y = -4; y < 1.5; y += 0.03) points.push_back(lidar_from_world * Eigen::Vector3d(x, y, 4.0));
    for (double z = -6; z < 4; z += 0.03) points.push_back(lidar_from_world * Eigen::Vector3d(x, 1.5, z));
  }
  return points;
}

StationImageEvidence Evidence(const Facade& f, uint32_t seed, const ImageConsistencyOptions& options) {
  std::mt19937 rng(seed * 7 + 1);
  StationImageEvidence evidence;
  evidence.rig = f.rig;
  evidence.stations.resize(static_cast<size_t>(f.num_stations));
  for (int k = 0; k < f.num_stations; ++k) {
    const std::vector<Eigen::Vector3d> scan = Scan(f, k);
    for (int c = 0; c < 2; ++c) {
      auto& view = evidence.stations[static_cast<size_t>(k)][static_cast<size_t>(c)];
      view.features = ViewFeatures(f, k, c, rng);
      view.features.FindRepeated(options.repeat_min_distance_px, options.max_repeat_angle);
      const Rigid3d cam_from_lidar =
          (c == 0 ? Rigid3d() : f.rig.right_from_left) * f.lidar_from_rig.Inverse();
      std::vector<Eigen::Vector3d> in_cam;
      for (const Eigen::Vector3d& p : scan) in_cam.push_back(cam_from_lidar * p);
      view.depth = DepthImage(c == 0 ? f.rig.left : f.rig.right, in_cam, options.depth_cell_px);
      view.usable = true;
    }
  }
  return evidence;
}

Rigid3d ShiftedAlongWall(const Rigid3d& motion, double shift_m) {
  Rigid3d shifted = motion;
  shifted.translation.x() += shift_m;
  return shifted;
}

TEST(ImageConsistency, TrueMotionsAlongARepeatedFacadeAreConfirmedEverywhere) {
  const ImageConsistencyOptions options;
  for (uint32_t seed : {1u, 2u, 3u}) {
    const Facade f = BuildFacade(seed);
    const StationImageEvidence evidence = Evidence(f, seed, options);
    for (auto [i, j] : {std::pair{0, 1}, std::pair{1, 2}, std::pair{0, 2}, std::pair{1, 3}}) {
      const ImageConsistency r = CheckImageConsistency(evidence, i, j, f.Motion(i, j), options);
      ASSERT_TRUE(r.checked) << "seed " << seed << " " << i << "-" << j;
      EXPECT_TRUE(r.valid) << "seed " << seed << " " << i << "-" << j << ": " << r.reason << " distinct " << r.distinct_rate << " repeated " << r.repeated_rate << " conflicts " << r.conflict_rate;
      EXPECT_GT(r.distinct_rate, 0.25) << "seed " << seed;
      EXPECT_LT(r.conflict_rate, 0.1) << "seed " << seed;
    }
  }
}

// Case 2 of issue 11: a motion shifted along the wall by the panels' period
// (or two) passes the grid check, but the image check sees that the panels'
// unique surroundings do not match.
TEST(ImageConsistency, ShiftByThePanelPeriodPassesTheGridCheckButNotTheImageCheck) {
  const ImageConsistencyOptions options;
  ScanGridOptions grid_options;
  for (uint32_t seed : {4u, 5u, 6u}) {
    const Facade f = BuildFacade(seed);
    const StationImageEvidence evidence = Evidence(f, seed, options);
    const ScanOccupancyGrid grid0(Scan(f, 0), grid_options);
    const ScanOccupancyGrid grid1(Scan(f, 1), grid_options);
    for (double periods : {-1.0, 1.0, 2.0}) {
      const Rigid3d wrong = ShiftedAlongWall(f.Motion(0, 1), periods * f.period);
      PairValidation grid;
      CheckGridConsistency(grid0, grid1, wrong, f.lidar_from_rig, 0.6, &grid);
      EXPECT_TRUE(grid.grid_valid) << "seed " << seed << ": r_c " << grid.rc_ij.ratio << " / "
                                   << grid.rc_ji.ratio;
      const ImageConsistency r = CheckImageConsistency(evidence, 0, 1, wrong, options);
      ASSERT_TRUE(r.checked) << "seed " << seed << " shift " << periods;
      EXPECT_FALSE(r.valid) << "seed " << seed << " shift " << periods;
      EXPECT_EQ(r.reason, "conflicts") << "seed " << seed << " shift " << periods;
      EXPECT_LT(r.distinct_rate, 0.1) << "seed " << seed;
      EXPECT_GT(r.conflict_rate, 0.2) << "seed " << seed;
    }
  }
}

TEST(ImageConsistency, ValidationRejectsTheShiftByTheImageCheckAndSaysSo) {
  const Facade f = BuildFacade(9);
  PairValidationOptions options;
  const StationImageEvidence evidence = Evidence(f, 9, options.image);
  StationGrids grids;
  for (int k = 0; k < f.num_stations; ++k) {
    grids.grids.push_back(std::make_unique<ScanOccupancyGrid>(Scan(f, k), options.grid));
  }
  const std::vector<MotionEdge> motions = {
      {0, 1, f.Motion(0, 1)},
      {1, 2, ShiftedAlongWall(f.Motion(1, 2), f.period)},
      {2, 3, f.Motion(2, 3)}};
  const std::vector<PairValidation> with_images =
      ValidateStationPairs(motions, grids, f.lidar_from_rig, options, nullptr, &evidence);
  EXPECT_TRUE(with_images[0].valid);
  EXPECT_FALSE(with_images[1].valid);
  EXPECT_TRUE(with_images[1].grid_valid);
  EXPECT_EQ(with_images[1].RejectedBy(), "image");
  EXPECT_TRUE(with_images[2].valid);
  // Without the images the shift passes: what the image check adds.
  const std::vector<PairValidation> grid_only =
      ValidateStationPairs(motions, grids, f.lidar_from_rig, options, nullptr, nullptr);
  EXPECT_TRUE(grid_only[1].valid);
}

// A motion 1 m towards the wall (4 m away): the grid check with its grazing
// margin scores such motions close to its threshold on the generated worlds
// (GridCheck.TrueMotionsPassAndDisplacedOnesFail); the image check sees the
// view's scale change by a third and fails it.
TEST(ImageConsistency, AMotionTowardsTheWallFailsTheImageCheck) {
  const ImageConsistencyOptions options;
  for (uint32_t seed : {31u, 32u, 33u}) {
    const Facade f = BuildFacade(seed);
    const StationImageEvidence evidence = Evidence(f, seed, options);
    for (auto [i, j] : {std::pair{0, 1}, std::pair{1, 2}, std::pair{0, 2}}) {
      Rigid3d towards = f.Motion(i, j);
      towards.translation.z() -= 1.0;  // station j taken 1 m nearer the wall
      const ImageConsistency r = CheckImageConsistency(evidence, i, j, towards, options);
      ASSERT_TRUE(r.checked) << "seed " << seed << " " << i << "-" << j;
      EXPECT_FALSE(r.valid) << "seed " << seed << " " << i << "-" << j << ": distinctive "
                            << r.distinct_rate << " repeated " << r.repeated_rate;
      const ImageConsistency truth = CheckImageConsistency(evidence, i, j, f.Motion(i, j), options);
      EXPECT_TRUE(truth.valid) << "seed " << seed << " " << i << "-" << j << ": " << truth.reason;
    }
  }
}

TEST(ImageFeatures, LookAlikesInAnotherImageAreCountedByPlace) {
  std::mt19937 rng(3);
  const std::array<uint8_t, 128> a = RandomDescriptor(rng), b = RandomDescriptor(rng),
                                 c = RandomDescriptor(rng);
  auto image = [](const std::vector<std::pair<Eigen::Vector2f, std::array<uint8_t, 128>>>& kps) {
    ImageFeatures features;
    for (const auto& [xy, d] : kps) {
      features.keypoints.push_back(xy);
      double sq = 0;
      for (uint8_t v : d) {
        features.descriptors.push_back(v);
        sq += v * v;
      }
      features.inverse_norms.push_back(static_cast<float>(1 / std::sqrt(sq)));
    }
    return features;
  };
  const ImageFeatures source = image({{{10, 10}, a}, {{50, 50}, b}, {{90, 90}, c}});
  // a twice far apart, b twice within 5 px (one place), c not at all.
  const ImageFeatures other =
      image({{{100, 10}, a}, {{300, 200}, a}, {{40, 40}, b}, {{43, 44}, b}});
  const std::vector<uint8_t> found = source.LookAlikesIn(other, 12, 0.3);
  EXPECT_EQ(found, (std::vector<uint8_t>{2, 1, 0}));
  EXPECT_EQ(source.LookAlikesIn(ImageFeatures(), 12, 0.3), (std::vector<uint8_t>{0, 0, 0}));
  // The other way: other's two a's each have one look-alike here, its b's
  // one (the source's single b).
  EXPECT_EQ(other.LookAlikesIn(source, 12, 0.3), (std::vector<uint8_t>{1, 1, 1, 1}));
  // Both ways from one product: the same as each way alone.
  const auto both = source.LookAlikesBothWays(other, 12, 0.3);
  EXPECT_EQ(both.first, found);
  EXPECT_EQ(both.second, other.LookAlikesIn(source, 12, 0.3));
  // Two a's far apart in the source too: other's a's see two places.
  const ImageFeatures twice = image({{{10, 10}, a}, {{200, 150}, a}, {{50, 50}, b}});
  const auto twice_both = twice.LookAlikesBothWays(other, 12, 0.3);
  EXPECT_EQ(twice_both.first, (std::vector<uint8_t>{2, 2, 1}));
  EXPECT_EQ(twice_both.second, (std::vector<uint8_t>{2, 2, 1, 1}));
  EXPECT_EQ(twice_both.second, other.LookAlikesIn(twice, 12, 0.3));
}

// Every station's images compared with their partners' (each pair's product
// computed once for both sides): the same marks as each image compared with
// each of its partners alone.
TEST(ImageFeatures, RepeatedAcrossStationsMarksBothSidesOfAComparison) {
  std::mt19937 rng(5);
  std::vector<std::array<uint8_t, 128>> pool;
  for (int k = 0; k < 30; ++k) pool.push_back(RandomDescriptor(rng));
  std::uniform_int_distribution<int> pick(0, 29);
  std::uniform_real_distribution<float> at(0, 600);
  StationImageEvidence evidence;
  evidence.stations.resize(5);
  for (auto& views : evidence.stations) {
    for (auto& view : views) {
      ImageFeatures& f = view.features;
      for (int k = 0; k < 60; ++k) {
        f.keypoints.emplace_back(at(rng), at(rng));
        const auto& d = pool[static_cast<size_t>(pick(rng))];
        double sq = 0;
        for (uint8_t v : d) {
          f.descriptors.push_back(v);
          sq += v * v;
        }
        f.inverse_norms.push_back(static_cast<float>(1 / std::sqrt(sq)));
      }
      f.repeated.assign(f.keypoints.size(), 0);
    }
  }
  // Not symmetric: 0 compares with 1 and 2, 1 with 0, 2 with 3, 4 with 0.
  const std::vector<std::vector<size_t>> partners = {{1, 2}, {0}, {3}, {}, {0}};
  ImageConsistencyOptions options;
  options.repeat_compare_stations = 6;
  StationImageEvidence expected = evidence;
  for (size_t s = 0; s < partners.size(); ++s) {
    for (int c : {0, 1}) {
      ImageFeatures& f = expected.stations[s][c].features;
      for (size_t t : partners[s]) {
        const auto found = f.LookAlikesIn(evidence.stations[t][c].features,
                                          options.repeat_min_distance_px,
                                          options.max_repeat_angle);
        for (size_t a = 0; a < found.size(); ++a) f.repeated[a] |= found[a] == 2 ? 1 : 0;
      }
    }
  }
  MarkRepeatedAcrossStations(partners, options, 2, &evidence);
  size_t num_marked = 0;
  for (size_t s = 0; s < partners.size(); ++s) {
    for (int c : {0, 1}) {
      EXPECT_EQ(evidence.stations[s][c].features.repeated, expected.stations[s][c].features.repeated)
          << "station " << s << " camera " << c;
      for (uint8_t r : evidence.stations[s][c].features.repeated) num_marked += r;
    }
  }
  EXPECT_GT(num_marked, 50u);  // the pool of 30 descriptors repeats: many marks
  // Station 3 compares with nobody: nothing marked.
  for (int c : {0, 1}) {
    for (uint8_t r : evidence.stations[3][c].features.repeated) EXPECT_EQ(r, 0);
  }
}

// Panels 6 m apart, wider than a view 4 m from the wall and filling most of
// it: no image of the two
// near stations shows a panel twice, so their own images call the panels'
// keypoints distinctive. A motion shifted by the period then confirms them
// all, and the unique texture around them is seen by neither image at the
// true place (the stations are a period apart): nothing conflicts. Stations 2
// and 3 stand 7-8 m farther back and see two panels: through their images
// the panels' keypoints are found to repeat, and the shift fails.
TEST(ImageConsistency, APatternRepeatedOnlyAcrossStationsIsFoundThroughTheirImages) {
  for (uint32_t seed : {21u, 22u, 23u}) {
    Facade f = BuildFacade(seed, 6.0, 600);
    f.num_stations = 4;
    f.placements = {{0.0, 0.0}, {6.0, 0.0}, {3.0, 8.0}, {1.0, 7.0}};
    ImageConsistencyOptions options;
    StationImageEvidence evidence = Evidence(f, seed, options);
    const Rigid3d shifted = ShiftedAlongWall(f.Motion(0, 1), f.period);
    const ImageConsistency before = CheckImageConsistency(evidence, 0, 1, shifted, options);
    ASSERT_TRUE(before.checked) << "seed " << seed;
    EXPECT_TRUE(before.valid) << "seed " << seed << ": " << before.reason
                              << " (own images alone should miss the repetition)";
    // Partners: each near station's best partners are the far ones.
    const std::vector<std::vector<size_t>> partners = {{2, 3, 1}, {2, 3, 0}, {0, 1, 3}, {0, 1, 2}};
    MarkRepeatedAcrossStations(partners, options, 2, &evidence);
    const ImageConsistency after = CheckImageConsistency(evidence, 0, 1, shifted, options);
    ASSERT_TRUE(after.checked) << "seed " << seed;
    EXPECT_FALSE(after.valid) << "seed " << seed << ": distinctive " << after.distinct_rate
                              << " repeated " << after.repeated_rate;
    EXPECT_EQ(after.reason, "only_repeated") << "seed " << seed;
    EXPECT_EQ(before.num_repeated_covisible, 0u) << "seed " << seed;
    EXPECT_GT(after.num_repeated_covisible, 400u) << "seed " << seed;
    // The true motions between the far station and a near one still pass.
    for (int near : {0, 1}) {
      for (int far : {2, 3}) {
        const ImageConsistency r =
            CheckImageConsistency(evidence, near, far, f.Motion(near, far), options);
        EXPECT_TRUE(r.valid) << "seed " << seed << " " << near << "-" << far << ": " << r.reason;
      }
    }
    // Bad partner lists are refused.
    EXPECT_THROW(MarkRepeatedAcrossStations({{1}}, options, 1, &evidence), std::invalid_argument);
    EXPECT_THROW(MarkRepeatedAcrossStations({{5}, {0}, {0}, {0}}, options, 1, &evidence),
                 std::invalid_argument);
  }
}

TEST(ImageConsistency, BadOptionsAreNamed) {
  ImageConsistencyOptions options;
  options.max_descriptor_angle = 0;
  std::string error;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_NE(error.find("max_descriptor_angle"), std::string::npos);
  options = ImageConsistencyOptions();
  options.min_covisible = 0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_NE(error.find("min_covisible"), std::string::npos);
}

// The mapper frees the descriptors through the joint adjustment and reads
// them back: the same bytes, no check while they are out, and a database
// whose rows changed meanwhile named.
TEST(StationImageEvidence, DescriptorsReleasedAndReloadedAreThoseOfTheDatabase) {
  test::TempDir dir;
  const std::string path = dir.File("db.db");
  std::vector<std::array<uint8_t, 128>> written(7);
  for (size_t r = 0; r < written.size(); ++r) {
    for (size_t c = 0; c < 128; ++c) written[r][c] = static_cast<uint8_t>((r * 37 + c * 11) % 251);
  }
  uint32_t image_id = 0;
  {
    Database db = Database::Create(path);
    const uint32_t camera_id =
        db.WriteCamera(Camera::FromFocalLength(CameraModelId::kPinhole, 500, 640, 480));
    image_id = db.WriteImage({0, "left/000000.png", camera_id});
    db.WriteDescriptors(image_id, written);
  }
  StationImageEvidence evidence;
  evidence.stations.resize(2);
  ImageFeatures& features = evidence.stations[0][0].features;
  features.image_id = image_id;
  features.keypoints.assign(written.size(), Eigen::Vector2f(10, 20));
  for (const auto& row : written) {
    features.descriptors.insert(features.descriptors.end(), row.begin(), row.end());
  }
  const std::vector<uint8_t> original = features.descriptors;

  ReleaseDescriptors(&evidence);
  EXPECT_TRUE(evidence.descriptors_released);
  EXPECT_TRUE(features.descriptors.empty());
  EXPECT_THROW(CheckImageConsistency(evidence, 0, 1, Rigid3d(), ImageConsistencyOptions()),
               std::logic_error);
  {
    const Database db = Database::Open(path);
    ReloadDescriptors(db, &evidence);
  }
  EXPECT_FALSE(evidence.descriptors_released);
  EXPECT_EQ(features.descriptors, original);

  // A row that no longer matches the keypoints (the image's features
  // replaced in the database while the descriptors were out).
  ReleaseDescriptors(&evidence);
  features.keypoints.emplace_back(30, 40);
  const Database db = Database::Open(path);
  try {
    ReloadDescriptors(db, &evidence);
    FAIL() << "a changed descriptor row was taken";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("image " + std::to_string(image_id)), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("7 rows of 128 for 8 keypoints"), std::string::npos)
        << e.what();
  }
}

TEST(DepthImage, KeepsTheNearestDepthAndRefusesDepthEdges) {
  const Camera camera = Camera::FromFocalLength(CameraModelId::kPinhole, 500, 400, 300);
  std::vector<Eigen::Vector3d> points;
  // A wall at 5 m on the left half, another at 2 m on the right half, and a
  // far point behind the near wall.
  for (double u = 0.5; u < 400; u += 2) {
    for (double v = 0.5; v < 300; v += 2) {
      const double z = u < 200 ? 5.0 : 2.0;
      const Eigen::Vector2d ray = camera.CamFromImg({u, v});
      points.emplace_back(ray.x() * z, ray.y() * z, z);
    }
  }
  points.emplace_back(0.3 * 8, 0, 8);  // behind the near wall, at pixel (350, 150)
  const DepthImage depth(camera, points, 4);
  EXPECT_NEAR(depth.DepthAt({100, 150}, 0.1), 5.0, 1e-6);
  EXPECT_NEAR(depth.DepthAt({300, 150}, 0.1), 2.0, 1e-6);
  EXPECT_NEAR(depth.NearestAt({350.2, 150.2}), 2.0, 1e-6);
  EXPECT_EQ(depth.DepthAt({200, 150}, 0.1), 0.0);  // the edge between them
}

}  // namespace
}  // namespace colmap_lidar
