#include "stereo_rig/stations.h"

#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "stereo_rig/station_tracks.h"
#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;
using test::TempDir;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

RigConfig LeftRightRig() {
  RigConfig rig;
  rig.cameras.resize(2);
  rig.cameras[0].image_prefix = "left/";
  rig.cameras[0].ref_sensor = true;
  rig.cameras[1].image_prefix = "right/";
  return rig;
}

std::vector<DatabaseImage> Images(const std::vector<std::string>& names) {
  std::vector<DatabaseImage> images;
  for (size_t i = 0; i < names.size(); ++i) {
    images.push_back({static_cast<uint32_t>(i + 1), names[i], 1});
  }
  return images;
}

// The message of the std::exception `E` that `f` throws ("" if none).
template <typename E, typename F>
std::string ThrownMessage(F&& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  ADD_FAILURE() << "nothing thrown";
  return "";
}

// --- Grouping images into stations ---------------------------------------

TEST(Stations, GroupsLeftAndRightImagesByName) {
  const StationSet set = GroupImagesIntoStations(
      Images({"right/000001.png", "left/000001.png", "left/000000.png", "right/000000.png"}),
      LeftRightRig(), "");
  ASSERT_EQ(set.stations.size(), 2u);
  EXPECT_EQ(set.stations[0].name, "000000");
  EXPECT_EQ(set.stations[0].left_image_id, 3u);
  EXPECT_EQ(set.stations[0].right_image_id, 4u);
  EXPECT_EQ(set.stations[1].name, "000001");
  EXPECT_EQ(set.stations[1].left_image_id, 2u);
  EXPECT_EQ(set.stations[1].right_image_id, 1u);
  EXPECT_TRUE(set.stations[1].has_stereo());
  EXPECT_FALSE(set.stations[1].has_scan());
  EXPECT_TRUE(set.warnings.empty());  // no LiDAR folder given: no scan warnings
  EXPECT_TRUE(set.unmatched_images.empty());
  ASSERT_EQ(set.station_of_image.size(), 4u);
  EXPECT_EQ(set.station_of_image.at(1).station_index, 1);
  EXPECT_EQ(set.station_of_image.at(1).camera, kRightCamera);
  EXPECT_EQ(set.station_of_image.at(3).station_index, 0);
  EXPECT_EQ(set.station_of_image.at(3).camera, kLeftCamera);
}

TEST(Stations, LeftIsTheReferenceCameraWhereverTheConfigListsIt) {
  RigConfig rig;
  rig.cameras.resize(2);
  rig.cameras[0].image_prefix = "cam1/";
  rig.cameras[1].image_prefix = "cam0/";
  rig.cameras[1].ref_sensor = true;
  const StationSet set = GroupImagesIntoStations(Images({"cam0/a.jpg", "cam1/a.jpg"}), rig, "");
  ASSERT_EQ(set.stations.size(), 1u);
  EXPECT_EQ(set.stations[0].left_image_id, 1u);
  EXPECT_EQ(set.stations[0].image_id(kRightCamera), 2u);
}

TEST(Stations, NameKeepsSubfoldersAndDropsOnlyTheExtension) {
  const StationSet set = GroupImagesIntoStations(
      Images({"left/seq1/000012.jpg", "right/seq1/000012.jpg", "left/a.b.png", "left/c"}),
      LeftRightRig(), "");
  ASSERT_EQ(set.stations.size(), 3u);
  EXPECT_EQ(set.stations[0].name, "a.b");
  EXPECT_EQ(set.stations[1].name, "c");
  EXPECT_EQ(set.stations[2].name, "seq1/000012");
  EXPECT_TRUE(set.stations[2].has_stereo());
}

TEST(Stations, KeepsStationsMissingAnImageWithAWarning) {
  const StationSet set = GroupImagesIntoStations(
      Images({"left/000007.png", "right/000008.png", "left/000009.png", "right/000009.png"}),
      LeftRightRig(), "");
  ASSERT_EQ(set.stations.size(), 3u);
  EXPECT_EQ(set.stations[0].left_image_id, 1u);
  EXPECT_FALSE(set.stations[0].right_image_id);
  EXPECT_FALSE(set.stations[1].left_image_id);
  EXPECT_EQ(set.stations[1].right_image_id, 2u);
  ASSERT_EQ(set.warnings.size(), 2u);
  EXPECT_THAT(set.warnings[0], HasSubstr("station 000007: no right image (right/000007.*)"));
  EXPECT_THAT(set.warnings[1], HasSubstr("station 000008: no left image (left/000008.*)"));
}

TEST(Stations, ListsImagesMatchingNoPrefix) {
  const StationSet set = GroupImagesIntoStations(
      Images({"left/000000.png", "extra/000000.png", "right/000000.png", "leftover.png"}),
      LeftRightRig(), "");
  EXPECT_EQ(set.stations.size(), 1u);
  EXPECT_THAT(set.unmatched_images, ElementsAre("extra/000000.png", "leftover.png"));
  EXPECT_EQ(set.station_of_image.count(2), 0u);
}

TEST(Stations, PrefixesMatchingNoImageThrowNamingThemAndAnImage) {
  const std::string message = ThrownMessage<std::runtime_error>([] {
    GroupImagesIntoStations(Images({"cam0/000000.png", "cam1/000000.png"}), LeftRightRig(), "");
  });
  EXPECT_THAT(message, HasSubstr("'left/', 'right/'"));
  EXPECT_THAT(message, HasSubstr("cam0/000000.png"));
  EXPECT_THAT(
      ThrownMessage<std::runtime_error>([] { GroupImagesIntoStations({}, LeftRightRig(), ""); }),
      HasSubstr("the database holds no images"));
}

TEST(Stations, RefusesRigsWithoutTwoCameras) {
  RigConfig mono = LeftRightRig();
  mono.cameras.pop_back();
  EXPECT_THAT(ThrownMessage<std::invalid_argument>(
                  [&] { GroupImagesIntoStations(Images({"left/0.png"}), mono, ""); }),
              HasSubstr("exactly 2 cameras (left = reference, right), this one has 1"));
  RigConfig triple = LeftRightRig();
  triple.cameras.push_back(triple.cameras[1]);
  triple.cameras[2].image_prefix = "middle/";
  EXPECT_THAT(ThrownMessage<std::invalid_argument>(
                  [&] { GroupImagesIntoStations(Images({"left/0.png"}), triple, ""); }),
              HasSubstr("this one has 3"));
  RigConfig no_ref = LeftRightRig();
  no_ref.cameras[0].ref_sensor = false;
  EXPECT_THAT(ThrownMessage<std::invalid_argument>(
                  [&] { GroupImagesIntoStations(Images({"left/0.png"}), no_ref, ""); }),
              HasSubstr("exactly one of the rig's 2 cameras to be the reference"));
}

TEST(Stations, RefusesTwoImagesForOneCameraOfAStation) {
  EXPECT_THAT(
      ThrownMessage<std::runtime_error>([] {
        GroupImagesIntoStations(Images({"left/000001.png", "left/000001.jpg"}), LeftRightRig(), "");
      }),
      HasSubstr("'left/000001.png' and 'left/000001.jpg' are both camera 'left/' of "
                "station 000001"));
}

// --- LiDAR scans ----------------------------------------------------------

TEST(Stations, FindsScansAsPcdThenPlyThenBin) {
  TempDir dir;
  for (const char* file :
       {"000000.pcd", "000001.ply", "000002.bin", "000004.ply", "000004.bin", "000004.pcd.txt"}) {
    test::WriteStringToFile(dir.File(file), "scan");
  }
  fs::create_directory(dir.File("000005.pcd"));  // a folder is no scan
  EXPECT_EQ(FindLidarScan(dir.path(), "000000"), dir.File("000000.pcd"));
  EXPECT_EQ(FindLidarScan(dir.path(), "000001"), dir.File("000001.ply"));
  EXPECT_EQ(FindLidarScan(dir.path(), "000002"), dir.File("000002.bin"));
  EXPECT_EQ(FindLidarScan(dir.path(), "000003"), "");
  EXPECT_EQ(FindLidarScan(dir.path(), "000004"), dir.File("000004.ply"));
  EXPECT_EQ(FindLidarScan(dir.path(), "000005"), "");
}

TEST(Stations, StationsWithoutScanAreKeptWithAWarning) {
  TempDir dir;
  test::WriteStringToFile(dir.File("000000.bin"), "scan");
  const StationSet set = GroupImagesIntoStations(
      Images({"left/000000.png", "right/000000.png", "left/000003.png", "right/000003.png"}),
      LeftRightRig(), dir.path());
  ASSERT_EQ(set.stations.size(), 2u);
  EXPECT_EQ(set.stations[0].lidar_path, dir.File("000000.bin"));
  EXPECT_TRUE(set.stations[0].has_scan());
  EXPECT_EQ(set.stations[1].lidar_path, "");
  EXPECT_THAT(set.warnings,
              ElementsAre("station 000003: no LiDAR scan in " + dir.path() +
                          " (.pcd, .ply or .bin); it takes no part in the LiDAR checks"));
}

TEST(Stations, MissingLidarFolderThrowsNamingIt) {
  TempDir dir;
  const std::string missing = dir.File("no_such_folder");
  EXPECT_THAT(ThrownMessage<std::runtime_error>([&] {
                GroupImagesIntoStations(Images({"left/0.png"}), LeftRightRig(), missing);
              }),
              HasSubstr(missing + ": not a folder"));
}

// --- Rig intrinsics against the database ----------------------------------

TEST(Stations, ListsDatabaseCamerasWhoseIntrinsicsDifferFromTheRig) {
  RigConfig rig = LeftRightRig();
  rig.cameras[0].camera_model_id = CameraModelId::kPinhole;
  rig.cameras[0].camera_params = {500, 501, 320, 240};
  rig.cameras[1].camera_model_id = CameraModelId::kPinhole;
  rig.cameras[1].camera_params = {500, 501, 321, 240};
  Camera left = Camera::FromFocalLength(CameraModelId::kPinhole, 500, 640, 480);
  left.camera_id = 1;
  left.params = {500, 501, 320, 240};
  Camera right = Camera::FromFocalLength(CameraModelId::kSimpleRadial, 500, 640, 480);
  right.camera_id = 2;
  std::vector<DatabaseImage> images = {
      {1, "left/0.png", 1}, {2, "right/0.png", 2}, {3, "left/1.png", 1}, {4, "other/0.png", 3}};
  const std::vector<IntrinsicsMismatch> mismatches =
      CheckRigIntrinsicsAgainstDatabase({left, right}, images, rig);
  ASSERT_EQ(mismatches.size(), 1u);
  EXPECT_EQ(mismatches[0].camera_id, 2u);
  EXPECT_EQ(mismatches[0].rig_camera_index, 1);
  EXPECT_EQ(mismatches[0].description,
            "database camera 2 (images right/...): SIMPLE_RADIAL [500, 320, 240, 0], "
            "rig config: PINHOLE [500, 501, 321, 240]");

  // A rig camera without intrinsics is not checked.
  rig.cameras[1].camera_model_id.reset();
  rig.cameras[1].camera_params.clear();
  EXPECT_TRUE(CheckRigIntrinsicsAgainstDatabase({left, right}, images, rig).empty());

  // One database camera for both folders: it differs from the right camera's.
  rig.cameras[1].camera_model_id = CameraModelId::kPinhole;
  rig.cameras[1].camera_params = {500, 501, 321, 240};
  images[1].camera_id = 1;
  const auto shared = CheckRigIntrinsicsAgainstDatabase({left, right}, images, rig);
  ASSERT_EQ(shared.size(), 1u);
  EXPECT_EQ(shared[0].camera_id, 1u);
  EXPECT_EQ(shared[0].rig_camera_index, 1);
  EXPECT_THAT(shared[0].description, HasSubstr("shared by the images of 2 rig cameras"));

  images[1].camera_id = 7;
  EXPECT_THAT(ThrownMessage<std::runtime_error>([&] {
                CheckRigIntrinsicsAgainstDatabase({left, right}, images, rig);
              }),
              HasSubstr("image 'right/0.png' refers to camera 7"));
}

// --- Tracks between two stations -------------------------------------------

using ViewPair = std::pair<StationView, StationView>;
using MatchesByViewPair = std::map<ViewPair, FeatureMatches>;

// Hand-made inlier matches among the views i, j (station a) and k, l
// (station b), point2D_idx chosen so that each track is recognisable:
//   ijk  [10, 20, 30, -]     ijl [11, 21, -, 41]     ikl [12, -, 32, 42]
//   jkl  [-, 23, 33, 43] (closed by a redundant j-l match)
//   ijkl [14, 24, 34, 44]
//   2-view: i15-k35 (cross), i16-j26 (stereo)
//   inconsistent: i17-k37-l47 and i17-l48 join keypoints 47 and 48 of l.
MatchesByViewPair SceneMatches() {
  return {
      {{kViewI, kViewJ}, {{10, 20}, {11, 21}, {14, 24}, {16, 26}}},
      {{kViewK, kViewL}, {{32, 42}, {33, 43}, {34, 44}, {37, 47}}},
      {{kViewI, kViewK}, {{10, 30}, {12, 32}, {14, 34}, {15, 35}, {17, 37}}},
      {{kViewI, kViewL}, {{17, 48}}},
      {{kViewJ, kViewK}, {{23, 33}}},
      {{kViewJ, kViewL}, {{21, 41}, {23, 43}}},
  };
}

using Track = std::array<std::optional<uint32_t>, kNumStationViews>;
constexpr std::nullopt_t kNone = std::nullopt;

std::vector<Track> TrackViews(const StationPairTracks& tracks) {
  std::vector<Track> views;
  for (const StationTrack& track : tracks.tracks) views.push_back(track.point2D_idx);
  return views;
}

// Station a is "000001" (images 3 left, 4 right), station b "000000"
// (images 1, 2): every cross pair is stored with b's image first, so reading
// it in view order swaps its columns. `configs` overrides CALIBRATED.
struct TrackDatabase {
  TempDir dir;
  std::string path = dir.File("database.db");
  StationSet stations;

  explicit TrackDatabase(const std::map<ViewPair, int>& configs = {}) {
    Database db = Database::Create(path);
    const uint32_t camera_id =
        db.WriteCamera(Camera::FromFocalLength(CameraModelId::kPinhole, 500, 640, 480));
    std::vector<DatabaseImage> images;
    for (const char* name :
         {"left/000000.png", "right/000000.png", "left/000001.png", "right/000001.png"}) {
      DatabaseImage image{0, name, camera_id};
      image.image_id = db.WriteImage(image);
      db.WriteKeypoints(image.image_id, std::vector<Keypoint>(50, Keypoint{100, 100}));
      images.push_back(image);
    }
    stations = GroupImagesIntoStations(images, LeftRightRig(), "");
    const std::array<uint32_t, kNumStationViews> image_of_view = {3, 4, 1, 2};
    for (const auto& [views, matches] : SceneMatches()) {
      TwoViewGeometry geometry;
      const auto config = configs.find(views);
      geometry.config = config == configs.end()
                            ? static_cast<int>(TwoViewGeometryConfig::kCalibrated)
                            : config->second;
      geometry.inlier_matches = matches;
      db.WriteTwoViewGeometry(image_of_view[views.first], image_of_view[views.second], geometry);
    }
  }
  const Station& a() const { return stations.stations[1]; }
  const Station& b() const { return stations.stations[0]; }
};

TEST(StationTracks, ClassifiesTracksByTheViewsThatSeeThem) {
  const TrackDatabase scene;
  ASSERT_EQ(scene.a().left_image_id, 3u);
  const StationPairTracks tracks =
      BuildStationPairTracks(Database::Open(scene.path), scene.a(), scene.b());
  EXPECT_THAT(TrackViews(tracks), ElementsAre(Track{kNone, 23, 33, 43}, Track{10, 20, 30, kNone},
                                              Track{11, 21, kNone, 41}, Track{12, kNone, 32, 42},
                                              Track{14, 24, 34, 44}));
  EXPECT_THAT(tracks.count_by_type, ElementsAre(1, 1, 1, 1, 1));
  EXPECT_EQ(tracks.num_two_view, 2);
  EXPECT_EQ(tracks.num_inconsistent, 1);
  EXPECT_EQ(tracks.tracks[0].type(), ViewType::kJKL);
  EXPECT_EQ(tracks.tracks[0].num_views(), 3);
  EXPECT_EQ(tracks.tracks[4].type(), ViewType::kFourView);
  EXPECT_EQ(tracks.tracks[4].num_views(), 4);
}

TEST(StationTracks, SwappingTheStationsSwapsTheViews) {
  const TrackDatabase scene;
  const StationPairTracks tracks =
      BuildStationPairTracks(Database::Open(scene.path), scene.b(), scene.a());
  // Views now (k, l, i, j): the ijk track [10, 20, 30, -] is seen as
  // [30, -, 10, 20], of type ikl.
  EXPECT_THAT(TrackViews(tracks), ElementsAre(Track{kNone, 41, 11, 21}, Track{30, kNone, 10, 20},
                                              Track{32, 42, 12, kNone}, Track{33, 43, kNone, 23},
                                              Track{34, 44, 14, 24}));
  EXPECT_THAT(tracks.count_by_type, ElementsAre(1, 1, 1, 1, 1));
}

TEST(StationTracks, DegenerateAndUndefinedPairsAreIgnored) {
  // i-l DEGENERATE: the inconsistent track loses i17-l48 and becomes
  // ikl [17, -, 37, 47]. j-l UNDEFINED: ijl loses j21-l41 (2-view i11-j21
  // left); jkl keeps j23-k33-l43 through j-k and k-l.
  const TrackDatabase scene(
      {{{kViewI, kViewL}, static_cast<int>(TwoViewGeometryConfig::kDegenerate)},
       {{kViewJ, kViewL}, static_cast<int>(TwoViewGeometryConfig::kUndefined)}});
  const StationPairTracks tracks =
      BuildStationPairTracks(Database::Open(scene.path), scene.a(), scene.b());
  EXPECT_THAT(TrackViews(tracks), ElementsAre(Track{kNone, 23, 33, 43}, Track{10, 20, 30, kNone},
                                              Track{12, kNone, 32, 42}, Track{14, 24, 34, 44},
                                              Track{17, kNone, 37, 47}));
  EXPECT_THAT(tracks.count_by_type, ElementsAre(1, 0, 2, 1, 1));
  EXPECT_EQ(tracks.num_two_view, 3);
  EXPECT_EQ(tracks.num_inconsistent, 0);
}

// A lookup over hand-made geometries keyed by image ids in the order asked.
TwoViewGeometryLookup Lookup(const std::map<std::pair<uint32_t, uint32_t>, TwoViewGeometry>& g) {
  return [g](uint32_t id1, uint32_t id2) -> std::optional<TwoViewGeometry> {
    const auto it = g.find({id1, id2});
    if (it == g.end()) return std::nullopt;
    return it->second;
  };
}

TwoViewGeometry Calibrated(FeatureMatches matches) {
  TwoViewGeometry geometry;
  geometry.config = static_cast<int>(TwoViewGeometryConfig::kCalibrated);
  geometry.inlier_matches = std::move(matches);
  return geometry;
}

TEST(StationTracks, StationWithoutRightImageGivesOnlyIklTracks) {
  // Views i = 1, j missing, k = 2, l = 3.
  const StationPairTracks tracks = BuildStationPairTracks(
      {1u, kNone, 2u, 3u},
      Lookup({{{1, 2}, Calibrated({{5, 6}, {7, 8}})}, {{2, 3}, Calibrated({{6, 9}})}}));
  EXPECT_THAT(TrackViews(tracks), ElementsAre(Track{5, kNone, 6, 9}));
  EXPECT_THAT(tracks.count_by_type, ElementsAre(0, 0, 1, 0, 0));
  EXPECT_EQ(tracks.num_two_view, 1);
}

TEST(StationTracks, PairsWithoutInliersOrRowAreSkipped) {
  TwoViewGeometry empty = Calibrated({});
  const StationPairTracks tracks =
      BuildStationPairTracks({1u, 2u, 3u, 4u}, Lookup({{{1, 2}, empty}}));
  EXPECT_TRUE(tracks.tracks.empty());
  EXPECT_EQ(tracks.num_two_view, 0);
  EXPECT_THAT(tracks.count_by_type, ElementsAre(0, 0, 0, 0, 0));
}

TEST(StationTracks, OneImageForTwoViewsIsRefused) {
  EXPECT_THAT(ThrownMessage<std::invalid_argument>([] {
                BuildStationPairTracks({1u, 2u, 2u, 3u}, Lookup({}));
              }),
              HasSubstr("image 2 is given for two views"));
}

TEST(StationTracks, ViewTypesHaveTheCsvNames) {
  EXPECT_EQ(ViewTypeName(ViewType::kIJK), "3view_ijk");
  EXPECT_EQ(ViewTypeName(ViewType::kIJL), "3view_ijl");
  EXPECT_EQ(ViewTypeName(ViewType::kIKL), "3view_ikl");
  EXPECT_EQ(ViewTypeName(ViewType::kJKL), "3view_jkl");
  EXPECT_EQ(ViewTypeName(ViewType::kFourView), "4view");
}

// --- Candidate station pairs ------------------------------------------------

TEST(StationTracks, CandidatePairsSumTheUsableCrossPairsInliers) {
  TempDir dir;
  const std::string path = dir.File("database.db");
  StationSet stations;
  {
    Database db = Database::Create(path);
    const uint32_t camera_id =
        db.WriteCamera(Camera::FromFocalLength(CameraModelId::kPinhole, 500, 640, 480));
    std::vector<DatabaseImage> images;
    // Images 1..6: stations 0, 1, 2 (left, right); 7 is no rig image.
    for (const char* name : {"left/0.png", "right/0.png", "left/1.png", "right/1.png", "left/2.png",
                             "right/2.png", "other/0.png"}) {
      DatabaseImage image{0, name, camera_id};
      image.image_id = db.WriteImage(image);
      images.push_back(image);
    }
    stations = GroupImagesIntoStations(images, LeftRightRig(), "");
    const auto write = [&db](uint32_t id1, uint32_t id2, size_t num_inliers,
                             TwoViewGeometryConfig config) {
      TwoViewGeometry geometry;
      geometry.config = static_cast<int>(config);
      for (uint32_t m = 0; m < num_inliers; ++m) geometry.inlier_matches.push_back({m, m});
      db.WriteTwoViewGeometry(id1, id2, geometry);
    };
    const auto calibrated = TwoViewGeometryConfig::kCalibrated;
    write(1, 2, 100, calibrated);  // stereo pairs do not count
    write(3, 4, 100, calibrated);
    write(1, 3, 6, calibrated);  // stations 0-1: 6 + 4 = 10
    write(4, 2, 4, TwoViewGeometryConfig::kUncalibrated);
    write(3, 6, 5, calibrated);                           // stations 1-2: 5
    write(1, 5, 20, TwoViewGeometryConfig::kDegenerate);  // stations 0-2: ignored
    write(2, 6, 20, TwoViewGeometryConfig::kUndefined);
    write(1, 7, 50, calibrated);  // not a rig image
  }
  const Database db = Database::Open(path);
  const auto candidates = CandidateStationPairs(db, stations, 5);
  ASSERT_EQ(candidates.size(), 2u);
  EXPECT_EQ(candidates[0].station_a, 0);
  EXPECT_EQ(candidates[0].station_b, 1);
  EXPECT_EQ(candidates[0].num_inlier_matches, 10);
  EXPECT_EQ(candidates[1].station_a, 1);
  EXPECT_EQ(candidates[1].station_b, 2);
  EXPECT_EQ(candidates[1].num_inlier_matches, 5);
  const auto strict = CandidateStationPairs(db, stations, 6);
  ASSERT_EQ(strict.size(), 1u);
  EXPECT_EQ(strict[0].station_b, 1);
  EXPECT_TRUE(CandidateStationPairs(db, stations, 11).empty());
}

}  // namespace
}  // namespace colmap_lidar
