// The LiDAR validation of relative motions (sfm/pair_validation.h) on
// scans simulated in generated worlds with known poses, and filter_pairs run
// as a user runs it.
#include "sfm/pair_validation.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "lidar/scan_io.h"
#include "sfm/relative_motions.h"
#include "tests/test_support.h"
#include "datasets/synth/render.h"
#include "datasets/synth/world.h"

namespace colmap_lidar {
namespace {

using test::TempDir;
using ::testing::HasSubstr;

double Deg(double d) { return d * M_PI / 180.0; }

// A generated world of 36 stations (about 1.25 m apart on the loops) and
// the scans of its first `num_scans` stations in their LiDAR frames.
struct ScannedWorld {
  synth::World world;
  std::vector<PointCloud> scans;

  // The true left_j_from_left_i.
  Rigid3d Motion(int i, int j) const {
    return world.stations[static_cast<size_t>(j)].rig_from_world *
           world.stations[static_cast<size_t>(i)].rig_from_world.Inverse();
  }
};

ScannedWorld ScanWorld(synth::Trajectory trajectory, uint32_t seed, int num_scans) {
  synth::WorldOptions options;
  options.trajectory = trajectory;
  options.seed = seed;
  options.num_stations = 36;
  ScannedWorld w{synth::BuildWorld(options), {}};
  synth::LidarOptions lidar;
  lidar.num_motor_steps = 12;  // a lighter sweep, still covering the sphere
  for (int k = 0; k < num_scans; ++k) {
    const Rigid3d lidar_from_world =
        w.world.lidar_from_rig * w.world.stations[static_cast<size_t>(k)].rig_from_world;
    w.scans.push_back(synth::SimulateScan(w.world.scene, lidar_from_world, lidar, seed * 100 + k));
  }
  return w;
}

// `motion` turned by `pitch_deg` about the rig's x axis (horizontal, to the
// right) and shifted by `shift` (rig frame: z forward, y down).
Rigid3d Perturbed(const Rigid3d& motion, double pitch_deg, const Eigen::Vector3d& shift) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(Deg(pitch_deg), Eigen::Vector3d::UnitX())),
                 shift) *
         motion;
}

// True motions pass both ways; a motion 1 m off towards the facade or pitched
// by 10 degrees fails, on several worlds and trajectories. (A turn about the
// vertical keeps the ground plane in place and is much harder to see: see
// docs/VALIDATION.md.)
// A finished model against its own scans: at the true poses the stations'
// scans agree; a station placed 1.5 m into the facade (as a folded model
// would) contradicts its neighbours, and they are named.
TEST(ModelScanContradictions, AStationPlacedWrongContradictsItsNeighbours) {
  for (uint32_t seed : {2u, 5u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    const ScannedWorld w = ScanWorld(synth::Trajectory::kLoop, seed, 4);
    StationGrids grids;
    for (const PointCloud& scan : w.scans) {
      grids.grids.push_back(std::make_unique<ScanOccupancyGrid>(scan.points, ScanGridOptions()));
    }
    std::vector<Rigid3d> rig_from_world;
    for (int k = 0; k < 4; ++k) rig_from_world.push_back(w.world.stations[static_cast<size_t>(k)].rig_from_world);
    const std::vector<int> model = {0, 1, 2, 3};
    size_t checked = 0;
    EXPECT_TRUE(FindModelScanContradictions(model, rig_from_world, grids, w.world.lidar_from_rig,
                                            11.5, 0.55, 2, &checked)
                    .empty());
    EXPECT_EQ(checked, 6u);
    // Station 2 moved 1.5 m forward, into the facade it faces.
    rig_from_world[2].translation -= Eigen::Vector3d(0, 0, 1.5);
    const std::vector<PairValidation> contradictions = FindModelScanContradictions(
        model, rig_from_world, grids, w.world.lidar_from_rig, 11.5, 0.55, 2, &checked);
    // At the mapper's 0.55 (the grid's grazing margin on): at least two of its
    // three neighbours.
    ASSERT_GE(contradictions.size(), 2u);
    for (const PairValidation& v : contradictions) {
      EXPECT_TRUE(v.station_i == 2 || v.station_j == 2);
      EXPECT_FALSE(v.grid_valid);
    }
  }
}

TEST(GridCheck, TrueMotionsPassAndDisplacedOnesFail) {
  for (const auto& [trajectory, seed] :
       std::vector<std::pair<synth::Trajectory, uint32_t>>{{synth::Trajectory::kLoop, 1},
                                                           {synth::Trajectory::kLoop, 7},
                                                           {synth::Trajectory::kCorridor, 3},
                                                           {synth::Trajectory::kSparse, 4}}) {
    SCOPED_TRACE("trajectory " + synth::TrajectoryName(trajectory) + " seed " +
                 std::to_string(seed));
    const ScannedWorld w = ScanWorld(trajectory, seed, 3);
    const ScanGridOptions options;  // the grazing margin on
    ScanGridOptions paper;
    paper.grazing_margin = false;
    std::vector<ScanOccupancyGrid> grids, paper_grids;
    for (const PointCloud& scan : w.scans) {
      grids.emplace_back(scan.points, options);
      paper_grids.emplace_back(scan.points, paper);
    }
    for (const auto& [i, j] : std::vector<std::pair<int, int>>{{0, 1}, {1, 2}, {0, 2}}) {
      PairValidation truth;
      CheckGridConsistency(grids[i], grids[j], w.Motion(i, j), w.world.lidar_from_rig, 0.6,
                           &truth);
      EXPECT_TRUE(truth.grid_checked);
      EXPECT_GT(truth.rc_ij.ratio, 0.75) << i << "-" << j;
      EXPECT_GT(truth.rc_ji.ratio, 0.75) << i << "-" << j;
      EXPECT_TRUE(truth.grid_valid);
      // Towards the facade (the rig's z looks at it) by 1 m. The paper's
      // one-cell margin fails it below 0.56: within the default 11.5 m range
      // the loop's facade leaves less free space in view than the 30 m it
      // once had (0.54 on seed 1). The grazing margin, which the rough ground
      // of real scans needs, lifts it to 0.57-0.62, close to the threshold:
      // such motions are the image check's to fail
      // (ImageConsistency.AMotionTowardsTheWallFailsTheImageCheck).
      const Rigid3d towards = Perturbed(w.Motion(i, j), 0, Eigen::Vector3d(0, 0, 1.0));
      PairValidation shifted;
      CheckGridConsistency(paper_grids[i], paper_grids[j], towards, w.world.lidar_from_rig, 0.6,
                           &shifted);
      EXPECT_LT(std::min(shifted.rc_ij.ratio, shifted.rc_ji.ratio), 0.56) << i << "-" << j;
      EXPECT_FALSE(shifted.grid_valid);
      PairValidation shifted_margin;
      CheckGridConsistency(grids[i], grids[j], towards, w.world.lidar_from_rig, 0.6,
                           &shifted_margin);
      EXPECT_LT(std::min(shifted_margin.rc_ij.ratio, shifted_margin.rc_ji.ratio),
                std::min(truth.rc_ij.ratio, truth.rc_ji.ratio) - 0.1)
          << i << "-" << j;
      PairValidation turned;
      CheckGridConsistency(grids[i], grids[j], Perturbed(w.Motion(i, j), 10, Eigen::Vector3d::Zero()),
                           w.world.lidar_from_rig, 0.6, &turned);
      EXPECT_LT(std::min(turned.rc_ij.ratio, turned.rc_ji.ratio), 0.5) << i << "-" << j;
      EXPECT_FALSE(turned.grid_valid);
    }
  }
}

// The motion is between left cameras; the grids are in the LiDAR frames. Taking
// the rig-frame motion for a LiDAR-frame one (the axes differ by 90 degrees)
// breaks the check: the conjugation by lidar_from_rig is what makes it work.
TEST(GridCheck, RigMotionIsMappedIntoTheLidarFrames) {
  const ScannedWorld w = ScanWorld(synth::Trajectory::kLoop, 2, 2);
  const ScanOccupancyGrid a(w.scans[0].points, ScanGridOptions());
  const ScanOccupancyGrid b(w.scans[1].points, ScanGridOptions());
  PairValidation right, wrong;
  CheckGridConsistency(a, b, w.Motion(0, 1), w.world.lidar_from_rig, 0.6, &right);
  CheckGridConsistency(a, b, w.Motion(0, 1), Rigid3d(), 0.6, &wrong);
  EXPECT_TRUE(right.grid_valid);
  EXPECT_FALSE(wrong.grid_valid);
  // By hand: r_c of a in b under lidar_from_rig * motion * lidar_from_rig^-1.
  const Rigid3d T = w.world.lidar_from_rig * w.Motion(0, 1) * w.world.lidar_from_rig.Inverse();
  Eigen::Isometry3d b_from_a = Eigen::Isometry3d::Identity();
  b_from_a.linear() = T.rotation.toRotationMatrix();
  b_from_a.translation() = T.translation;
  EXPECT_EQ(ComputeConsistencyRatio(a, b, b_from_a).confirmed, right.rc_ij.confirmed);
  EXPECT_EQ(ComputeConsistencyRatio(b, a, b_from_a.inverse()).known, right.rc_ji.known);
}

// The threshold is strict: "exceed".
TEST(GridCheck, ARatioEqualToTheThresholdFails) {
  const ScannedWorld w = ScanWorld(synth::Trajectory::kLoop, 3, 2);
  const ScanOccupancyGrid a(w.scans[0].points, ScanGridOptions());
  const ScanOccupancyGrid b(w.scans[1].points, ScanGridOptions());
  PairValidation r;
  CheckGridConsistency(a, b, w.Motion(0, 1), w.world.lidar_from_rig, 0.0, &r);
  const double lower = std::min(r.rc_ij.ratio, r.rc_ji.ratio);
  CheckGridConsistency(a, b, w.Motion(0, 1), w.world.lidar_from_rig, lower, &r);
  EXPECT_FALSE(r.grid_valid);
  CheckGridConsistency(a, b, w.Motion(0, 1), w.world.lidar_from_rig, lower - 1e-9, &r);
  EXPECT_TRUE(r.grid_valid);
}

// Scans that cannot be used (missing, truncated, wrong header, all NaN, no
// point in range) leave their stations without a grid and with a warning that
// names the file; nothing throws.
TEST(StationGrids, UnusableScansAreLeftOutWithAWarningNamingTheFile) {
  TempDir dir;
  const ScannedWorld w = ScanWorld(synth::Trajectory::kLoop, 4, 1);
  WritePcd(dir.File("good.pcd"), w.scans[0]);
  std::string text = test::ReadFileToString(dir.File("good.pcd"));
  test::WriteStringToFile(dir.File("truncated.pcd"), text.substr(0, text.size() / 2));
  test::WriteStringToFile(dir.File("header.pcd"), "# .PCD v0.7\nVERSION 0.7\nFIELDS a b c\n");
  PointCloud nan_cloud;
  nan_cloud.points.assign(10, Eigen::Vector3d::Constant(std::nan("")));
  WritePcd(dir.File("nan.pcd"), nan_cloud, PcdEncoding::kAscii);
  PointCloud far_cloud;
  for (int k = 0; k < 10; ++k) far_cloud.points.emplace_back(100, 0.1 * k, 0);
  WritePly(dir.File("far.ply"), far_cloud);
  const std::vector<std::string> paths = {dir.File("good.pcd"), dir.File("truncated.pcd"),
                                          dir.File("header.pcd"), dir.File("nan.pcd"),
                                          dir.File("far.ply"),  dir.File("missing.pcd"), ""};
  const StationGrids grids = BuildStationGrids(paths, ScanGridOptions(), 2, nullptr);
  ASSERT_EQ(grids.grids.size(), paths.size());
  EXPECT_TRUE(grids.grids[0]);
  for (size_t k = 1; k < paths.size(); ++k) EXPECT_FALSE(grids.grids[k]) << paths[k];
  EXPECT_EQ(grids.NumUsable(), 1u);
  ASSERT_EQ(grids.warnings.size(), 5u);  // the station without a scan is not warned about here
  EXPECT_THAT(grids.warnings[0], HasSubstr("truncated.pcd"));
  EXPECT_THAT(grids.warnings[1], HasSubstr("header.pcd"));
  EXPECT_THAT(grids.warnings[2], HasSubstr("nan.pcd: no finite points"));
  EXPECT_THAT(grids.warnings[3], HasSubstr("far.ply: no point within"));
  EXPECT_THAT(grids.warnings[4], HasSubstr("missing.pcd"));
  for (const std::string& warning : grids.warnings) {
    EXPECT_THAT(warning, HasSubstr("takes no part in the LiDAR checks"));
  }
}

// Four stations with all six motions, one of them wrong by 1 m: the grid check
// rejects it, the cycle check then runs on the five kept motions (every one
// in a consistent triplet) and a pair with a station without scan is kept
// unchecked by the grid.
TEST(ValidateStationPairs, GridThenCyclesOnTheKeptPairs) {
  const ScannedWorld w = ScanWorld(synth::Trajectory::kLoop, 5, 4);
  StationGrids grids;
  for (const PointCloud& scan : w.scans) {
    grids.grids.push_back(std::make_unique<ScanOccupancyGrid>(scan.points, ScanGridOptions()));
  }
  grids.grids.push_back(nullptr);  // station 4: no scan
  std::vector<MotionEdge> motions;
  for (int i = 0; i < 4; ++i) {
    for (int j = i + 1; j < 4; ++j) motions.push_back({i, j, w.Motion(i, j)});
  }
  motions[1].j_from_i = Perturbed(motions[1].j_from_i, 0, Eigen::Vector3d(0, 0, 1.0));  // 0-2
  motions.push_back({3, 4, Rigid3d()});
  PairValidationOptions options;
  options.cycle_check = true;
  const std::vector<PairValidation> r =
      ValidateStationPairs(motions, grids, w.world.lidar_from_rig, options, nullptr);
  ASSERT_EQ(r.size(), 7u);
  for (size_t m = 0; m < 6; ++m) {
    EXPECT_TRUE(r[m].grid_checked);
    EXPECT_EQ(r[m].grid_valid, m != 1) << m;
    EXPECT_EQ(r[m].cycle_checked, m != 1) << m;
  }
  // Kept: 0-1, 0-3, 1-2, 1-3, 2-3: triplets (0,1,3) and (1,2,3).
  EXPECT_EQ(r[0].cycle.num_checks, 1);  // 0-1 in (0,1,3)
  EXPECT_EQ(r[4].cycle.num_checks, 2);  // 1-3 in both
  for (size_t m : {0, 2, 3, 4, 5}) {
    EXPECT_EQ(r[m].cycle.success_rate, 1.0) << m;
    EXPECT_TRUE(r[m].valid) << m;
  }
  EXPECT_FALSE(r[1].valid);
  EXPECT_FALSE(r[6].grid_checked);
  EXPECT_TRUE(r[6].grid_valid);
  EXPECT_EQ(r[6].cycle.num_checks, 0);
  EXPECT_TRUE(r[6].valid);
  // Indices outside the grids are refused.
  EXPECT_THROW(ValidateStationPairs({{0, 9, Rigid3d()}}, grids, Rigid3d(), options, nullptr),
               std::invalid_argument);
  options.min_consistency_ratio = 1.5;
  EXPECT_THROW(ValidateStationPairs(motions, grids, Rigid3d(), options, nullptr),
               std::invalid_argument);
}

// A database of three stations (six images, all 15 pairs verified).
struct StationDatabase {
  std::string path;
  StationSet stations;
};

StationDatabase MakeStationDatabase(const TempDir& dir) {
  StationDatabase s{dir.File("database.db"), {}};
  Database db = Database::Create(s.path);
  Camera camera;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = 640;
  camera.height = 480;
  camera.params = {500, 500, 320, 240};
  db.WriteCamera(camera);
  std::vector<DatabaseImage> images;
  for (const char* side : {"left/", "right/"}) {
    for (int k = 0; k < 3; ++k) {
      const std::string name = std::string(side) + "00000" + std::to_string(k) + ".png";
      images.push_back({db.WriteImage({0, name, 1}), name, 1});
    }
  }
  for (size_t a = 0; a < images.size(); ++a) {
    for (size_t b = a + 1; b < images.size(); ++b) {
      TwoViewGeometry geometry;
      geometry.config = 2;  // CALIBRATED
      for (uint32_t m = 0; m < 20; ++m) geometry.inlier_matches.push_back({m, m + 1});
      db.WriteTwoViewGeometry(images[a].image_id, images[b].image_id, geometry);
    }
  }
  RigConfig rig = ParseRigConfig(R"([{"cameras": [
      {"image_prefix": "left/", "ref_sensor": true},
      {"image_prefix": "right/", "cam_from_rig_rotation": [1, 0, 0, 0],
       "cam_from_rig_translation": [-0.4, 0, 0]}]}])", "rig");
  s.stations = GroupImagesIntoStations(images, rig, "");
  return s;
}

// Every image pair between the two stations of a rejected pair (4 of them)
// becomes DEGENERATE without inliers, the originals are saved, the others are
// untouched; a second run finds them marked already.
TEST(MarkRejectedPairsDegenerate, MarksTheFourImagePairsAndKeepsTheOriginals) {
  TempDir dir;
  const StationDatabase s = MakeStationDatabase(dir);
  std::vector<PairValidation> validations(2);
  validations[0].station_i = 0;
  validations[0].station_j = 1;
  validations[0].valid = false;
  validations[1].station_i = 1;
  validations[1].station_j = 2;
  {
    Database db = Database::Open(s.path, Database::Mode::kReadWrite);
    const RejectionSummary summary = MarkRejectedPairsDegenerate(&db, s.stations, validations);
    EXPECT_EQ(summary.station_pairs_rejected, 1u);
    EXPECT_EQ(summary.image_pairs_marked, 4u);
    EXPECT_EQ(summary.image_pairs_already_marked, 0u);
    EXPECT_EQ(db.NumBackedUpTwoViewGeometries(), 4u);
  }
  {
    const Database db = Database::Open(s.path, Database::Mode::kReadOnly);
    int degenerate = 0, untouched = 0;
    for (const TwoViewGeometryRow& row : db.ReadAllTwoViewGeometries()) {
      const StationImage a = s.stations.station_of_image.at(row.image_id1);
      const StationImage b = s.stations.station_of_image.at(row.image_id2);
      const bool rejected = std::min(a.station_index, b.station_index) == 0 &&
                            std::max(a.station_index, b.station_index) == 1;
      if (rejected) {
        EXPECT_EQ(row.geometry.config, 1);
        EXPECT_TRUE(row.geometry.inlier_matches.empty());
        ++degenerate;
      } else {
        EXPECT_EQ(row.geometry.config, 2);
        EXPECT_EQ(row.geometry.inlier_matches.size(), 20u);
        ++untouched;
      }
    }
    EXPECT_EQ(degenerate, 4);
    EXPECT_EQ(untouched, 11);
  }
  Database db = Database::Open(s.path, Database::Mode::kReadWrite);
  const RejectionSummary again = MarkRejectedPairsDegenerate(&db, s.stations, validations);
  EXPECT_EQ(again.image_pairs_marked, 0u);
  EXPECT_EQ(again.image_pairs_already_marked, 4u);
  EXPECT_EQ(db.RestoreTwoViewGeometries(), 4u);
  for (const TwoViewGeometryRow& row : db.ReadAllTwoViewGeometries()) {
    EXPECT_EQ(row.geometry.config, 2);
    EXPECT_EQ(row.geometry.inlier_matches.size(), 20u);
  }
}

// With reject_unvalidated the station pair without a motion (0-2) goes too;
// the three left-right pairs within a station stay.
TEST(MarkRejectedPairsDegenerate, UnvalidatedStationPairsAreMarkedOnRequest) {
  TempDir dir;
  const StationDatabase s = MakeStationDatabase(dir);
  std::vector<PairValidation> validations(2);
  validations[0].station_i = 0;
  validations[0].station_j = 1;
  validations[0].valid = false;
  validations[1].station_i = 2;  // either order
  validations[1].station_j = 1;
  Database db = Database::Open(s.path, Database::Mode::kReadWrite);
  const RejectionSummary summary =
      MarkRejectedPairsDegenerate(&db, s.stations, validations, /*reject_unvalidated=*/true);
  EXPECT_EQ(summary.station_pairs_rejected, 1u);
  EXPECT_EQ(summary.station_pairs_unvalidated, 1u);
  EXPECT_EQ(summary.image_pairs_marked, 8u);
  int kept_within = 0, kept_between = 0;
  for (const TwoViewGeometryRow& row : db.ReadAllTwoViewGeometries()) {
    const int a = s.stations.station_of_image.at(row.image_id1).station_index;
    const int b = s.stations.station_of_image.at(row.image_id2).station_index;
    const bool kept = row.geometry.config == 2;
    if (a == b) {
      EXPECT_TRUE(kept);
      ++kept_within;
    } else if (std::min(a, b) == 1 && std::max(a, b) == 2) {
      EXPECT_TRUE(kept);
      ++kept_between;
    } else {
      EXPECT_FALSE(kept) << a << "-" << b;
    }
  }
  EXPECT_EQ(kept_within, 3);
  EXPECT_EQ(kept_between, 4);
}

TEST(WritePairValidationCsv, HeaderIsTheContractAndChecksNotRunAreNan) {
  TempDir dir;
  const StationDatabase s = MakeStationDatabase(dir);
  std::vector<PairValidation> v(2);
  v[0].station_i = 0;
  v[0].station_j = 1;
  v[0].grid_checked = true;
  v[0].rc_ij.ratio = 0.875;
  v[0].rc_ji.ratio = 0.5;
  v[0].grid_valid = false;
  v[0].valid = false;
  v[1].station_i = 1;
  v[1].station_j = 2;
  v[1].cycle_checked = true;
  v[1].cycle.success_rate = 0.75;
  WritePairValidationCsv(dir.File("v.csv"), s.stations, v);
  EXPECT_EQ(test::ReadFileToString(dir.File("v.csv")),
            "station_i,station_j,rc_ij,rc_ji,grid_valid,success_rate,cycle_valid,valid,"
            "image_distinct_rate,image_conflict_rate,image_valid,rejected_by,"
            "decided_by,backbone_mahalanobis_sq,backbone_unconstrained\n"
            "000000,000001,0.875000,0.500000,0,nan,1,0,nan,nan,1,grid,grid,nan,\n"
            "000001,000002,nan,nan,1,0.750000,1,1,nan,nan,1,,cycle,nan,\n");
}

// filter_pairs as a user runs it, on a generated world: a database of six
// stations, their scans (the last station's scan truncated), the true motions
// of the stations up to three apart except two wrong ones. 0-3 (1.5 m off) is
// rejected by the grid check; 2-5 (turned by 20 degrees) cannot be grid-checked
// (broken scan) and fails both its triplets; every other motion is kept with
// --Validation.min_success_rate 0.5. The CSV, the summary and the database say so.
TEST(FilterPairs, RejectsWrongMotionsMarksTheDatabaseAndWarnsAboutABrokenScan) {
  TempDir dir;
  const int n = 6;
  const ScannedWorld w = ScanWorld(synth::Trajectory::kLoop, 6, n);
  const std::string lidar_dir = dir.File("lidar");
  std::filesystem::create_directories(lidar_dir);
  char name[16];
  for (int k = 0; k < n; ++k) {
    std::snprintf(name, sizeof(name), "%06d", k);
    if (k == n - 1) {
      const std::string path = lidar_dir + "/" + name + ".ply";
      WritePly(path, w.scans[static_cast<size_t>(k)]);
      const std::string text = test::ReadFileToString(path);
      test::WriteStringToFile(path, text.substr(0, text.size() - 100));
    } else {
      WritePcd(lidar_dir + "/" + name + ".pcd", w.scans[static_cast<size_t>(k)]);
    }
  }
  // Database: images left/ and right/ of the stations, every pair verified.
  const std::string db_path = dir.File("database.db");
  {
    Database db = Database::Create(db_path);
    Camera camera;
    camera.width = 640;
    camera.height = 480;
    camera.params = {500, 500, 320, 240};
    db.WriteCamera(camera);
    std::vector<uint32_t> ids;
    for (const char* side : {"left/", "right/"}) {
      for (int k = 0; k < n; ++k) {
        std::snprintf(name, sizeof(name), "%06d", k);
        ids.push_back(db.WriteImage({0, std::string(side) + name + ".png", 1}));
      }
    }
    for (size_t a = 0; a < ids.size(); ++a) {
      for (size_t b = a + 1; b < ids.size(); ++b) {
        TwoViewGeometry geometry;
        geometry.config = 2;
        for (uint32_t m = 0; m < 40; ++m) geometry.inlier_matches.push_back({m, m});
        db.WriteTwoViewGeometry(ids[a], ids[b], geometry);
      }
    }
  }
  RigConfig rig;
  rig.cameras.resize(2);
  rig.cameras[0].image_prefix = "left/";
  rig.cameras[0].ref_sensor = true;
  rig.cameras[1].image_prefix = "right/";
  rig.cameras[1].cam_from_rig = w.world.right_from_left;
  rig.lidar_from_rig = w.world.lidar_from_rig;
  WriteRigConfig(rig, dir.File("rig.json"));
  {
    std::ofstream csv(dir.File("motions.csv"));
    csv << "station_i,station_j,view_type,num_correspondences,num_inliers,qw,qx,qy,qz,tx,ty,tz\n";
    csv.precision(17);
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n && j <= i + 3; ++j) {
        Rigid3d m = w.Motion(i, j);
        if (i == 0 && j == 3) m = Perturbed(m, 0, Eigen::Vector3d(0, 0, 1.5));
        if (i == 2 && j == 5) m = Perturbed(m, 20, Eigen::Vector3d::Zero());
        const Vector7d p = m.ToParams();
        csv << "00000" << i << ",00000" << j << ",4view,100,90";
        for (int k = 0; k < 7; ++k) csv << "," << p[k];
        csv << "\n";
      }
    }
  }
  const test::CommandResult r = test::RunCommand(
      std::string(COLMAP_LIDAR_MAPPER_EXE) + " filter_pairs --database_path " + db_path +
      " --rig_config " + dir.File("rig.json") + " --lidar_path " + lidar_dir +
      " --motions_path " + dir.File("motions.csv") + " --output_path " +
      dir.File("validation.csv") + " --Validation.cycle_check 1 --Validation.min_success_rate 0.5 --num_threads 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("000005.ply"));
  EXPECT_THAT(r.err, HasSubstr("takes no part in the LiDAR checks"));
  EXPECT_THAT(r.out, HasSubstr("station pairs: 12"));
  EXPECT_THAT(r.out, HasSubstr("5 of 6 scans usable): 9 checked, 1 rejected, 3 not checked"));
  EXPECT_THAT(r.out, HasSubstr("11 checked, 1 rejected"));
  EXPECT_THAT(r.out, HasSubstr("valid: 10, rejected: 2"));
  EXPECT_THAT(r.out, HasSubstr("8 image pairs of the rejected station pairs marked DEGENERATE"));
  std::map<std::string, std::string> rows;
  std::istringstream csv(test::ReadFileToString(dir.File("validation.csv")));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line,
            "station_i,station_j,rc_ij,rc_ji,grid_valid,success_rate,cycle_valid,valid,"
            "image_distinct_rate,image_conflict_rate,image_valid,rejected_by,"
            "decided_by,backbone_mahalanobis_sq,backbone_unconstrained");
  while (std::getline(csv, line)) rows[line.substr(0, 13)] = line;
  ASSERT_EQ(rows.size(), 12u);
  // The database has no descriptors: the image check cannot run.
  EXPECT_THAT(rows["000000,000003"], ::testing::EndsWith(",0,nan,1,0,nan,nan,1,grid,grid,nan,"));
  EXPECT_EQ(rows["000002,000005"],
            "000002,000005,nan,nan,1,0.000000,0,0,nan,nan,1,cycle,cycle,nan,");
  EXPECT_THAT(rows["000003,000005"], ::testing::EndsWith(",1,0.500000,1,1,nan,nan,1,,cycle,nan,"));
  EXPECT_THAT(rows["000000,000001"], ::testing::EndsWith(",1,1.000000,1,1,nan,nan,1,,cycle,nan,"));
  const Database db = Database::Open(db_path, Database::Mode::kReadOnly);
  EXPECT_EQ(db.NumBackedUpTwoViewGeometries(), 8u);
  // A table that cannot be written (its folder would be inside a file) fails
  // before any work, and no mark is made; before, the whole validation ran
  // and only then did the table fail.
  EXPECT_THAT(r.err, HasSubstr("occupancy grids:"));
  const std::string unwritable = dir.File("validation.csv") + "/again.csv";
  const test::CommandResult again = test::RunCommand(
      std::string(COLMAP_LIDAR_MAPPER_EXE) + " filter_pairs --database_path " + db_path +
      " --rig_config " + dir.File("rig.json") + " --lidar_path " + lidar_dir +
      " --motions_path " + dir.File("motions.csv") + " --output_path " + unwritable +
      " --Validation.cycle_check 1 --Validation.min_success_rate 0.5 --num_threads 2");
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_THAT(again.err, HasSubstr(unwritable + ": cannot write the validation table"));
  EXPECT_THAT(again.err, Not(HasSubstr("occupancy grids:")));
  EXPECT_EQ(Database::Open(db_path, Database::Mode::kReadOnly).NumBackedUpTwoViewGeometries(), 8u);
}

TEST(FilterPairs, BadInputIsNamed) {
  TempDir dir;
  const StationDatabase s = MakeStationDatabase(dir);
  test::WriteStringToFile(dir.File("rig.json"), R"([{"cameras": [
      {"image_prefix": "left/", "ref_sensor": true},
      {"image_prefix": "right/", "cam_from_rig_rotation": [1, 0, 0, 0],
       "cam_from_rig_translation": [-0.4, 0, 0]}]}])");
  test::WriteStringToFile(
      dir.File("motions.csv"),
      "station_i,station_j,view_type,num_correspondences,num_inliers,qw,qx,qy,qz,tx,ty,tz\n"
      "000000,000007,4view,10,10,1,0,0,0,1,0,0\n");
  std::filesystem::create_directories(dir.File("lidar"));
  const std::string base = std::string(COLMAP_LIDAR_MAPPER_EXE) +
                           " filter_pairs --database_path " + s.path + " --motions_path " +
                           dir.File("motions.csv") + " --output_path " + dir.File("v.csv");
  // The rig has no LiDAR extrinsic.
  test::CommandResult r = test::RunCommand(base + " --rig_config " + dir.File("rig.json") +
                                           " --lidar_path " + dir.File("lidar"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("rig.json: the rig has no \"lidar\" object"));
  // No --lidar_path for the grid check.
  r = test::RunCommand(base + " --rig_config " + dir.File("rig.json"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--lidar_path is required"));
  // Cycle check only: the table names a station the database does not have.
  r = test::RunCommand(base + " --rig_config " + dir.File("rig.json") +
                       " --Validation.grid_check 0 --Validation.cycle_check 1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("motions.csv: station 000007 is not a station of"));
  // A threshold out of range, given in the old spellings: they still set
  // their options, each with a deprecation warning.
  r = test::RunCommand(base + " --rig_config " + dir.File("rig.json") +
                       " --no_grid_check --cycle_check --min_success_rate 2");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("min_success_rate must be in"));
  EXPECT_THAT(r.err, HasSubstr("warning: --no_grid_check is deprecated; use --Validation.grid_check 0"));
  EXPECT_THAT(r.err, HasSubstr("warning: --cycle_check is deprecated; use --Validation.cycle_check 1"));
  EXPECT_THAT(r.err, HasSubstr("warning: --min_success_rate is deprecated; use "
                               "--Validation.min_success_rate"));
  // The backbone check needs the motions' covariances, which a table lacks.
  r = test::RunCommand(base + " --rig_config " + dir.File("rig.json") +
                       " --Validation.grid_check 0 --Validation.cycle_check 1"
                       " --Validation.backbone_check 1");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--Validation.backbone_check 1 tests each motion with its "
                               "covariance, which " + dir.File("motions.csv")));
  EXPECT_FALSE(std::filesystem::exists(dir.File("v.csv")));
  // Nothing was changed.
  const Database db = Database::Open(s.path, Database::Mode::kReadOnly);
  EXPECT_EQ(db.NumBackedUpTwoViewGeometries(), 0u);
}

}  // namespace
}  // namespace colmap_lidar
