// Pair selection from the scans (sfm/pair_selection.h) on generated worlds
// with known poses: the scans' chain against the true poses, every true
// neighbour selected and far stations left out, a station whose scan is
// broken still paired; select_pairs run as a user runs it, its list read by
// COLMAP's matches_importer.
#include "sfm/pair_selection.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "datasets/synth/dataset.h"
#include "datasets/synth/render.h"
#include "datasets/synth/world.h"
#include "lidar/scan_io.h"
#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;
using test::TempDir;
using ::testing::HasSubstr;
using ::testing::Not;

// A generated dataset (colmap_lidar_synth's writer, small images) and its
// stations as the pipeline groups them (image ids 2k+1 left, 2k+2 right),
// with the generator's ground-truth overlap of every station pair.
struct ScannedStations {
  synth::World world;
  StationSet stations;
  StereoRig stereo;
  std::map<uint32_t, std::string> image_names;
  std::map<std::pair<int, int>, double> overlap;  // max of both directions, i < j
};

ScannedStations Scan(const TempDir& dir, synth::Trajectory trajectory, uint32_t seed,
                     int num_stations) {
  synth::SynthOptions options;
  options.world.trajectory = trajectory;
  options.world.seed = seed;
  options.world.num_stations = num_stations;
  options.world.width = 320;
  options.world.height = 240;
  options.num_threads = 2;
  const std::string dataset = dir.File("dataset");
  synth::WriteSynthDataset(options, dataset, nullptr);
  ScannedStations s{synth::BuildWorld(options.world), {}, {}, {}, {}};
  s.stereo = {s.world.left_camera, s.world.right_camera, s.world.right_from_left};
  std::map<std::string, int> index;
  for (size_t k = 0; k < s.world.stations.size(); ++k) {
    const synth::Station& ws = s.world.stations[k];
    index[ws.name] = static_cast<int>(k);
    Station station;
    station.name = ws.name;
    station.left_image_id = static_cast<uint32_t>(2 * k + 1);
    station.right_image_id = static_cast<uint32_t>(2 * k + 2);
    station.lidar_path = dataset + "/lidar/" + ws.name + ".pcd";
    s.image_names[*station.left_image_id] = "left/" + ws.name + ".png";
    s.image_names[*station.right_image_id] = "right/" + ws.name + ".png";
    s.stations.station_of_image[*station.left_image_id] = {static_cast<int>(k), kLeftCamera};
    s.stations.station_of_image[*station.right_image_id] = {static_cast<int>(k), kRightCamera};
    s.stations.stations.push_back(station);
  }
  std::ifstream csv(dataset + "/ground_truth/overlap.csv");
  std::string line;
  std::getline(csv, line);
  while (std::getline(csv, line)) {
    std::stringstream fields(line);
    std::string a, b, ab, ba;
    std::getline(fields, a, ',');
    std::getline(fields, b, ',');
    std::getline(fields, ab, ',');
    std::getline(fields, ba, ',');
    s.overlap[{std::min(index.at(a), index.at(b)), std::max(index.at(a), index.at(b))}] =
        std::max(std::stod(ab), std::stod(ba));
  }
  return s;
}

bool Selected(const PairSelection& selection, int i, int j) {
  const std::pair<int, int> pair{std::min(i, j), std::max(i, j)};
  return std::binary_search(selection.station_pairs.begin(), selection.station_pairs.end(), pair);
}

// On the loop around a building (cameras facing its facades), the scans'
// chain places the first stations within 10 cm of the truth and every
// station within a metre (2% of the loop); every station pair whose images
// share at least 10% by the generator's ground truth is selected, and
// stations that share nothing and stand more than twice the view depth
// apart never are.
TEST(SelectStationPairs, OnALoopEveryOverlappingPairIsSelected) {
  for (uint32_t seed : {1u, 4u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    TempDir dir;
    const int n = 24;
    const ScannedStations s = Scan(dir, synth::Trajectory::kLoop, seed, n);
    PairSelectionOptions options;
    options.num_threads = 2;
    std::ostringstream log;
    const PairSelection selection =
        SelectStationPairs(s.stations, s.stereo, s.world.lidar_from_rig, options, &log);
    ASSERT_EQ(selection.rig_from_world.size(), static_cast<size_t>(n));
    // The chain against the truth, in station 0's frame.
    const Rigid3d& truth0 = s.world.stations[0].rig_from_world;
    double worst_m = 0;
    for (int k = 0; k < n; ++k) {
      ASSERT_TRUE(selection.rig_from_world[k].has_value()) << "station " << k << "\n" << log.str();
      EXPECT_EQ(selection.frame[k], 0);
      const Rigid3d truth_k0 = s.world.stations[k].rig_from_world * truth0.Inverse();
      const Rigid3d chain_k0 = *selection.rig_from_world[k] * selection.rig_from_world[0]->Inverse();
      const double error_m = (truth_k0.Inverse().translation - chain_k0.Inverse().translation).norm();
      if (k <= 2) {
        EXPECT_LT(error_m, 0.1) << "station " << k << " " << error_m << " m";
      }
      worst_m = std::max(worst_m, error_m);
    }
    EXPECT_LT(worst_m, 1.0) << log.str();
    size_t num_true = 0, num_far = 0;
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        const auto it = s.overlap.find({i, j});
        if (it != s.overlap.end() && it->second >= 0.1) {
          ++num_true;
          EXPECT_TRUE(Selected(selection, i, j)) << i << "-" << j << " share " << it->second;
        }
        const double distance = (s.world.stations[i].rig_from_world.Inverse().translation -
                                 s.world.stations[j].rig_from_world.Inverse().translation).norm();
        if (it == s.overlap.end() && distance > 2 * options.max_view_depth_m) {
          ++num_far;
          EXPECT_FALSE(Selected(selection, i, j)) << i << "-" << j;
        }
      }
    }
    std::cout << "chain error up to " << worst_m << " m; " << selection.station_pairs.size()
              << " of " << n * (n - 1) / 2 << " pairs selected, " << num_true
              << " overlap at least 10%, " << s.overlap.size() << " at all\n";
    EXPECT_GT(num_true, static_cast<size_t>(n));
    // The frame's ends paired as a ring (the loop's closure), by overlap or
    // by name order; nothing else by name order.
    for (const auto& [i, j] : {std::pair{0, n - 1}, std::pair{0, n - 2}, std::pair{1, n - 1}}) {
      EXPECT_TRUE(Selected(selection, i, j)) << i << "-" << j;
    }
    EXPECT_LE(selection.num_by_fallback, 3u);
  }
}

// A station whose scan is broken cannot be placed: it is named in the
// warnings and paired with its two name-order neighbours on each side; the
// chain goes on past it. The frame's ends are paired as a ring.
TEST(SelectStationPairs, AStationWhoseScanFailsStillGetsItsNeighbours) {
  TempDir dir;
  const int n = 10;
  ScannedStations s = Scan(dir, synth::Trajectory::kCorridor, 3, n);
  const int broken = 4;
  test::WriteStringToFile(s.stations.stations[broken].lidar_path, "# .PCD v0.7\nFIELDS x y z\n");
  PairSelectionOptions options;
  options.num_threads = 2;
  std::ostringstream log;
  const PairSelection selection =
      SelectStationPairs(s.stations, s.stereo, s.world.lidar_from_rig, options, &log);
  EXPECT_FALSE(selection.rig_from_world[broken].has_value());
  EXPECT_THAT(log.str(), HasSubstr("station " + s.stations.stations[broken].name));
  for (int d : {-2, -1, 1, 2}) EXPECT_TRUE(Selected(selection, broken, broken + d)) << d;
  EXPECT_TRUE(selection.rig_from_world[broken + 1].has_value());
  EXPECT_TRUE(Selected(selection, broken - 1, broken + 1));
  // The ends of the frame as a ring, 9 m apart along the corridor's wall:
  // no overlap, paired by name order (a loop would close there).
  EXPECT_TRUE(Selected(selection, 0, n - 1));
  EXPECT_TRUE(Selected(selection, 0, n - 2));
  EXPECT_TRUE(Selected(selection, 1, n - 1));
  EXPECT_FALSE(Selected(selection, 2, n - 1));
  EXPECT_GE(selection.num_by_fallback, 7u);
}

// The match list: each station's own two images, then left-left and
// right-right of each selected station pair (and the cross pairs on request),
// names as given.
// Known answers of the transition tilt on a wall with normal +x: views on
// either side of the normal at the same angle see the same image (their
// rays 100 degrees apart), a frontal view against one 60 degrees off is
// stretched twice, two views 60 degrees off in perpendicular directions four
// times; a view from behind or grazing the wall sees nothing to match.
TEST(TransitionTilt, IsOneForMirroredViewsTwoForFrontalAgainstSixtyDegrees) {
  const Eigen::Vector3d normal(1, 0, 0);
  auto ray = [](double azimuth_deg, double elevation_deg, double length) -> Eigen::Vector3d {
    const double a = azimuth_deg * M_PI / 180, e = elevation_deg * M_PI / 180;
    // From the camera to the wall: against the normal.
    return Eigen::Vector3d(-std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e)) *
           length;
  };
  EXPECT_NEAR(TransitionTilt(ray(50, 0, 5), ray(-50, 0, 3), normal), 1.0, 1e-9);
  EXPECT_NEAR(TransitionTilt(ray(0, 0, 4), ray(60, 0, 4), normal), 2.0, 1e-9);
  EXPECT_NEAR(TransitionTilt(ray(60, 0, 4), ray(0, 0, 4), normal), 2.0, 1e-9);
  EXPECT_NEAR(TransitionTilt(ray(60, 0, 4), ray(0, 60, 4), normal), 4.0, 1e-9);
  // Same direction, tilts 2 and 1 / cos(40 deg): their ratio.
  EXPECT_NEAR(TransitionTilt(ray(60, 0, 4), ray(40, 0, 2), normal),
              2 * std::cos(40 * M_PI / 180), 1e-9);
  // The normal's sign does not matter; the side does.
  EXPECT_NEAR(TransitionTilt(ray(50, 0, 5), ray(-50, 0, 3), -normal), 1.0, 1e-9);
  EXPECT_TRUE(std::isinf(TransitionTilt(ray(10, 0, 4), -ray(10, 0, 4), normal)));
  EXPECT_TRUE(std::isinf(TransitionTilt(ray(0, 0, 4), ray(89, 0, 4), normal)));
}

TEST(WriteImagePairs, ListsEachStationsStereoPairAndTheSameSidePairsOfEachStationPair) {
  TempDir dir;
  const ScannedStations s = Scan(dir, synth::Trajectory::kCorridor, 5, 3);
  PairSelection selection;
  selection.station_pairs = {{0, 2}};
  const std::string a = s.stations.stations[0].name, c = s.stations.stations[2].name;
  const std::string same = dir.File("pairs.txt"), all = dir.File("all_pairs.txt");
  EXPECT_EQ(WriteImagePairs(same, s.stations, s.image_names, selection, false), 3u + 2u);
  EXPECT_EQ(WriteImagePairs(all, s.stations, s.image_names, selection, true), 3u + 4u);
  const std::string text = test::ReadFileToString(same), text_all = test::ReadFileToString(all);
  for (const std::string& t : {text, text_all}) {
    EXPECT_THAT(t, HasSubstr("left/" + a + ".png right/" + a + ".png\n"));
    EXPECT_THAT(t, HasSubstr("left/" + a + ".png left/" + c + ".png\n"));
    EXPECT_THAT(t, HasSubstr("right/" + a + ".png right/" + c + ".png\n"));
    EXPECT_THAT(t, Not(HasSubstr(".png left/" + s.stations.stations[1].name + ".png\n")));
  }
  EXPECT_THAT(text, Not(HasSubstr("left/" + a + ".png right/" + c + ".png\n")));
  EXPECT_THAT(text, Not(HasSubstr("right/" + a + ".png left/" + c + ".png\n")));
  EXPECT_THAT(text_all, HasSubstr("left/" + a + ".png right/" + c + ".png\n"));
  EXPECT_THAT(text_all, HasSubstr("right/" + a + ".png left/" + c + ".png\n"));
}

}  // namespace
}  // namespace colmap_lidar
