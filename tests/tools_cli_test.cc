// colmap_lidar_synth and colmap_lidar_match_report run as a user runs them,
// the latter on COLMAP's own matching of a generated scene.
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include "colmap_ext/database.h"
#include "colmap_ext/sparse_model.h"
#include "tests/test_support.h"
#include "eval/match_report.h"

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;
using test::RunCommand;
using test::TempDir;

const std::string kTools = COLMAP_LIDAR_TOOLS_DIR;
const std::string kSynth = kTools + "/colmap_lidar_synth";

void ExpectUsageError(const std::string& args, const std::string& needle, int code) {
  const auto result = RunCommand(kSynth + " " + args);
  EXPECT_EQ(result.exit_code, code) << args << "\n" << result.err;
  EXPECT_NE(result.err.find(needle), std::string::npos) << args << "\n" << result.err;
}

TEST(SynthCli, BadOptionsGiveClearErrors) {
  TempDir dir;
  const std::string out = " --output_path " + dir.File("d");
  ExpectUsageError("--num_stations 0" + out, "num_stations must be between 1", 2);
  ExpectUsageError("--baseline -0.4" + out, "baseline must be positive", 2);
  ExpectUsageError("--trajectory spiral" + out, "unknown trajectory 'spiral'", 2);
  ExpectUsageError("--num_stations 3", "--output_path", 2);
  ExpectUsageError("--num_stations three" + out, "num_stations", 2);
  test::WriteStringToFile(dir.File("file"), "x");
  ExpectUsageError("--num_stations 2 --width 128 --height 96 --output_path " +
                       dir.File("file/d"),
                   dir.File("file"), 1);
  EXPECT_FALSE(fs::exists(dir.File("d")));
}

TEST(SynthCli, WritesADatasetAndRefusesToOverwriteIt) {
  TempDir dir;
  const std::string args = " --num_stations 3 --width 128 --height 96 --lidar_motor_steps 4 "
                           "--output_path " + dir.File("d");
  auto result = RunCommand(kSynth + args);
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.out.find("wrote"), std::string::npos) << result.out;
  EXPECT_TRUE(fs::exists(dir.File("d/lidar/000002.pcd")));
  result = RunCommand(kSynth + args);
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.err.find("exists"), std::string::npos) << result.err;
  result = RunCommand(kSynth + args + " --overwrite");
  EXPECT_EQ(result.exit_code, 0) << result.err;
}

// COLMAP's SIFT matching on a generated corridor: neighbouring stations
// match, and the repeated signs produce geometrically verified pairs between
// stations that see no common surface.
TEST(SynthCli, RepeatedSignsCauseVerifiedPairsBetweenStationsThatDoNotOverlap) {
  const std::string colmap = test::ColmapExecutable();
  if (colmap.empty()) GTEST_SKIP() << "the colmap program is not installed; skipping";
  TempDir dir;
  const std::string dataset = dir.File("d");
  auto result = RunCommand(kSynth + " --num_stations 12 --trajectory corridor --seed 5 "
                           "--width 640 --height 480 --num_sign_designs 1 "
                           "--lidar_motor_steps 2 --output_path " + dataset);
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const std::string db = dataset + "/database.db";
  result = RunCommand(std::string(COLMAP_LIDAR_MAPPER_EXE) +
                      " extract_and_match --max_num_features 1500 --colmap_path " + colmap +
                      " --dataset_path " + dataset);
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_EQ(nlohmann::json::parse(result.out)["num_images"], 24);
  // The rig's intrinsics are in the database.
  for (const Camera& camera : Database::Open(db).ReadAllCameras()) {
    EXPECT_EQ(camera.model_id, CameraModelId::kPinhole);
    EXPECT_NEAR(camera.params[0], 320 / std::tan(22.5 * M_PI / 180), 1e-9);
    EXPECT_EQ(camera.params[2], 320);
  }
  // A second run does not touch the existing database.
  result = RunCommand(std::string(COLMAP_LIDAR_MAPPER_EXE) + " extract_and_match --dataset_path " +
                      dataset);
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.err.find("exists"), std::string::npos) << result.err;

  const MatchReport report = ComputeMatchReport(db, dataset + "/ground_truth");
  EXPECT_EQ(report.num_stations, 12u);
  EXPECT_EQ(report.num_stereo_pairs_verified, 12u);
  for (const auto& [name, n] : report.keypoints_per_image) {
    EXPECT_GT(n, 500u) << name;
  }
  // Every pair of consecutive stations verifies.
  int consecutive = 0;
  for (const StationPairMatches& p : report.pairs) {
    if (std::stoi(p.station_j) == std::stoi(p.station_i) + 1 && p.overlap > 0) ++consecutive;
  }
  EXPECT_EQ(consecutive, 11);
  // The sign stations (2, 6 and 10 for 12 stations and one design) are 4 m
  // apart or more; some of those pairs share no surface yet verify through
  // the sign.
  ASSERT_FALSE(report.false_pairs.empty());
  int by_signs = 0;
  for (const StationPairMatches& p : report.false_pairs) by_signs += p.same_sign_seen ? 1 : 0;
  EXPECT_GE(by_signs, 1);

  // Relative motions of the station pairs: every pair of consecutive
  // stations gets a metric motion close to the truth.
  const std::string motions = dir.File("motions.csv");
  result = RunCommand(std::string(COLMAP_LIDAR_MAPPER_EXE) + " relative_motions --database_path " +
                      db + " --rig_config " + dataset + "/rig.json --output_path " + motions);
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.out.find("solved "), std::string::npos) << result.out;
  const SparseModel truth = ReadSparseModel(dataset + "/ground_truth");
  std::map<std::string, Rigid3d> left_from_world;
  for (const auto& [id, image] : truth.images) {
    if (image.name.rfind("left/", 0) == 0) left_from_world[image.name.substr(5, 6)] = image.cam_from_world;
  }
  std::ifstream csv(motions);
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "station_i,station_j,view_type,num_correspondences,num_inliers,qw,qx,qy,qz,tx,ty,tz");
  int num_consecutive = 0;
  while (std::getline(csv, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string field; std::getline(ss, field, ',');) f.push_back(field);
    ASSERT_EQ(f.size(), 12u) << line;
    if (std::stoi(f[1]) != std::stoi(f[0]) + 1) continue;
    ++num_consecutive;
    double p[7];
    for (int k = 0; k < 7; ++k) p[k] = std::stod(f[5 + static_cast<size_t>(k)]);
    const Rigid3d estimate = Rigid3d::FromParams(p);
    const Rigid3d actual = left_from_world.at(f[1]) * left_from_world.at(f[0]).Inverse();
    EXPECT_LT(RotationDistanceDeg(estimate.rotation, actual.rotation), /*max_rotation_deg=*/0.5)
        << line;
    EXPECT_LT((estimate.translation - actual.translation).norm(), /*max_translation_m=*/0.05)
        << line;
    EXPECT_NEAR(estimate.translation.norm() / actual.translation.norm(), 1.0,
                /*max_scale_error=*/0.01) << line;
  }
  EXPECT_EQ(num_consecutive, 11);

  // The command prints the same.
  result = RunCommand(kTools + "/colmap_lidar_match_report --database_path " + db +
                      " --ground_truth_path " + dataset + "/ground_truth --output_path " +
                      dir.File("report.json"));
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.out.find("verified pairs between stations that do not overlap: " +
                            std::to_string(report.false_pairs.size())),
            std::string::npos)
      << result.out;
  const nlohmann::json json = nlohmann::json::parse(test::ReadFileToString(dir.File("report.json")));
  EXPECT_EQ(json["num_false_station_pairs"], report.false_pairs.size());
}

}  // namespace
}  // namespace colmap_lidar
