// colmap_lidar_mapper without subcommand (sfm/lidar_mapper.h) on databases
// built from generated worlds with known poses: exact feature tracks (true
// scene points seen by the cameras, 0.5 px noise) stand in for COLMAP's
// matching, the scans are simulated. The models must come back metric and
// at the true poses.
#include "sfm/lidar_mapper.h"

#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <tuple>
#include <random>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "lidar/scan_io.h"
#include "colmap_ext/database.h"
#include "colmap_ext/rig_config.h"
#include "tests/test_support.h"
#include "eval/evaluation.h"
#include "datasets/synth/render.h"
#include "datasets/synth/world.h"

namespace colmap_lidar {
namespace {

// The figures the assertions check, for the log.
void PrintAccuracy(const ModelEvaluation& e) {
  std::cout << "ATE rigid " << e.rigid->ate_rmse_m << " m, scale error "
            << e.similarity->scale_error << ", rotation median "
            << (e.robust ? e.robust->inlier_rotation_median_deg : -1) << " deg\n";
}

using test::TempDir;
using ::testing::HasSubstr;
using ::testing::Not;
namespace fs = std::filesystem;

struct GeneratedInput {
  synth::World world;
  LidarMapperPaths paths;
  SparseModel truth;  // true poses of every image
};

// Every model of every stage of a report.json (the stages that have
// models), with its stage's name.
std::vector<std::pair<std::string, const nlohmann::json*>> ModelReports(
    const nlohmann::json& report) {
  std::vector<std::pair<std::string, const nlohmann::json*>> models;
  for (const auto& [stage, value] : report["stages"].items()) {
    if (!value.contains("models")) continue;
    for (const nlohmann::json& model : value["models"]) models.emplace_back(stage, &model);
  }
  return models;
}

// A world of `num_stations`, its database (cameras of the rig, keypoints of
// visible scene points, verified matches among all images that share
// points), scans, rig.json (the true rig, its lidar_from_rig turned by
// `extrinsic_error_deg` and moved by `extrinsic_error_m` if asked) and the
// true model.
GeneratedInput Generate(const TempDir& dir, synth::Trajectory trajectory, uint32_t seed,
                        int num_stations, const std::vector<int>& scanless_stations = {},
                        double extrinsic_error_m = 0, double extrinsic_error_deg = 0,
                        double pose_jitter = 1.0, bool faced_wall_points_only = false) {
  synth::WorldOptions options;
  options.trajectory = trajectory;
  options.seed = seed;
  options.pose_jitter = pose_jitter;
  options.num_stations = num_stations;
  options.width = 640;
  options.height = 480;
  GeneratedInput in{synth::BuildWorld(options), {}, {}};
  const synth::World& w = in.world;
  in.paths.database_path = dir.File("database.db");
  in.paths.lidar_path = dir.File("lidar");
  in.paths.rig_config_path = dir.File("rig.json");
  in.paths.output_path = dir.File("out");
  fs::create_directories(in.paths.lidar_path);
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0, 0.5);
  std::uniform_real_distribution<double> u(0, 1);
  // Views: left and right image of every station.
  struct View {
    std::string name;
    const Camera* camera;
    Rigid3d cam_from_world;
  };
  std::vector<View> views;
  for (const synth::Station& s : w.stations) {
    views.push_back({"left/" + s.name + ".png", &w.left_camera, s.rig_from_world});
    views.push_back({"right/" + s.name + ".png", &w.right_camera, w.right_from_left * s.rig_from_world});
  }
  // Scene points: rays through random pixels of every left image.
  std::vector<Eigen::Vector3d> points;
  for (size_t v = 0; v < views.size(); v += 2) {
    const Rigid3d world_from_cam = views[v].cam_from_world.Inverse();
    for (int k = 0; k < 150; ++k) {
      const Eigen::Vector2d pixel(u(rng) * 640, u(rng) * 480);
      const Eigen::Vector3d ray = world_from_cam.rotation * views[v].camera->CamFromImg(pixel).homogeneous();
      synth::Hit hit;
      if (!w.scene.Intersect(world_from_cam.translation, ray, 30, nullptr, &hit)) continue;
      if (faced_wall_points_only && (w.walls.empty() || hit.primitive != w.walls[0])) continue;
      points.push_back(hit.point);
    }
  }
  // Observations: every view that sees a point unoccluded, inside the image.
  std::vector<std::vector<Keypoint>> keypoints(views.size());
  std::vector<std::vector<std::pair<size_t, uint32_t>>> seen_by(points.size());
  for (size_t p = 0; p < points.size(); ++p) {
    for (size_t v = 0; v < views.size(); ++v) {
      const Eigen::Vector3d in_cam = views[v].cam_from_world * points[p];
      if (in_cam.z() < 0.5) continue;
      const Eigen::Vector2d pixel = views[v].camera->ImgFromCam(in_cam.head<2>() / in_cam.z());
      if (pixel.x() < 0 || pixel.y() < 0 || pixel.x() > 640 || pixel.y() > 480) continue;
      const Eigen::Vector3d center = views[v].cam_from_world.Inverse().translation;
      synth::Hit hit;
      if (w.scene.Intersect(center, points[p] - center, 1 - 1e-4, nullptr, &hit)) continue;
      seen_by[p].push_back({v, static_cast<uint32_t>(keypoints[v].size())});
      keypoints[v].push_back({static_cast<float>(pixel.x() + noise(rng)),
                              static_cast<float>(pixel.y() + noise(rng))});
    }
  }
  {
    Database db = Database::Create(in.paths.database_path);
    Camera left = w.left_camera, right = w.right_camera;
    left.camera_id = 0;
    right.camera_id = 0;
    const uint32_t left_id = db.WriteCamera(left);
    const uint32_t right_id = db.WriteCamera(right);
    std::vector<uint32_t> image_ids;
    for (size_t v = 0; v < views.size(); ++v) {
      image_ids.push_back(db.WriteImage({0, views[v].name, v % 2 == 0 ? left_id : right_id}));
      db.WriteKeypoints(image_ids.back(), keypoints[v]);
      Image image;
      image.image_id = image_ids.back();
      image.camera_id = v % 2 == 0 ? 1 : 2;
      image.name = views[v].name;
      image.cam_from_world = views[v].cam_from_world;
      in.truth.images[image.image_id] = image;
    }
    in.truth.cameras[1] = w.left_camera;
    in.truth.cameras[2] = w.right_camera;
    std::map<std::pair<size_t, size_t>, FeatureMatches> matches;
    for (const auto& observers : seen_by) {
      for (size_t a = 0; a < observers.size(); ++a) {
        for (size_t b = a + 1; b < observers.size(); ++b) {
          matches[{observers[a].first, observers[b].first}].push_back(
              {observers[a].second, observers[b].second});
        }
      }
    }
    for (const auto& [pair, m] : matches) {
      if (m.size() < 15) continue;
      TwoViewGeometry geometry;
      geometry.config = 2;
      geometry.inlier_matches = m;
      db.WriteMatches(image_ids[pair.first], image_ids[pair.second], m);
      db.WriteTwoViewGeometry(image_ids[pair.first], image_ids[pair.second], geometry);
    }
  }
  synth::LidarOptions lidar;
  lidar.num_motor_steps = 12;
  for (size_t s = 0; s < w.stations.size(); ++s) {
    if (std::find(scanless_stations.begin(), scanless_stations.end(), static_cast<int>(s)) !=
        scanless_stations.end()) {
      continue;
    }
    WritePcd(in.paths.lidar_path + "/" + w.stations[s].name + ".pcd",
             synth::SimulateScan(w.scene, w.lidar_from_rig * w.stations[s].rig_from_world, lidar,
                                 seed * 1000 + s));
  }
  RigConfig rig;
  rig.cameras.resize(2);
  rig.cameras[0].image_prefix = "left/";
  rig.cameras[0].ref_sensor = true;
  rig.cameras[1].image_prefix = "right/";
  rig.cameras[1].cam_from_rig = w.right_from_left;
  rig.lidar_from_rig = w.lidar_from_rig;
  if (extrinsic_error_m > 0 || extrinsic_error_deg > 0) {
    std::normal_distribution<double> gauss(0, 1);
    const Eigen::Vector3d axis = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
    const Eigen::Vector3d shift = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized();
    rig.lidar_from_rig->rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(extrinsic_error_deg * M_PI / 180, axis)) *
        w.lidar_from_rig.rotation;
    rig.lidar_from_rig->translation += extrinsic_error_m * shift;
  }
  WriteRigConfig(rig, in.paths.rig_config_path);
  return in;
}

// Every station in one metric model at the true poses (millimetres), the
// points triangulated, the cloud and the report written; on several worlds.
TEST(LidarMapper, BuildsOneMetricModelAtTheTruePoses) {
  // Corridors only: a loop needs about 36 stations for 1.25 m spacing, too
  // slow to generate here (docs/BENCHMARKS.md has loops through COLMAP).
  for (const auto& [trajectory, seed, n] : std::vector<std::tuple<synth::Trajectory, uint32_t, int>>{
           {synth::Trajectory::kCorridor, 4, 10}, {synth::Trajectory::kCorridor, 9, 12}}) {
    SCOPED_TRACE(synth::TrajectoryName(trajectory) + " seed " + std::to_string(seed));
    TempDir dir;
    const GeneratedInput in = Generate(dir, trajectory, seed, n);
    std::ostringstream out, err;
    LidarMapperOptions options;
    options.num_threads = 2;
    ASSERT_EQ(RunLidarMapper(in.paths, options, out, err), 0) << err.str();
    EXPECT_THAT(out.str(), HasSubstr("[5/6] joint bundle adjustment"));
    EXPECT_THAT(out.str(), HasSubstr("[6/6] output"));
    EXPECT_FALSE(fs::exists(in.paths.output_path + "/1"));
    const SparseModel model = ReadSparseModel(in.paths.output_path + "/0");
    model.CheckConsistency();
    EXPECT_EQ(model.images.size(), static_cast<size_t>(2 * n));
    EXPECT_GT(model.points3D.size(), 200u);
    const ModelEvaluation e = EvaluateModel(model, in.truth, std::nullopt, std::nullopt);
    EXPECT_EQ(e.num_registered, static_cast<size_t>(2 * n));
    ASSERT_TRUE(e.similarity.has_value()) << e.alignment_failure;
    // After the joint bundle adjustment, 0.5 px noise. Rotations from the
    // robust alignment, which uses orientations: centres on a line leave the
    // roll of a centre-only fit free.
    PrintAccuracy(e);
    EXPECT_LT(e.rigid->ate_rmse_m, 0.005);
    EXPECT_LT(e.similarity->scale_error, 0.002);
    ASSERT_TRUE(e.robust.has_value()) << e.robust_failure;
    EXPECT_EQ(e.robust->NumWrong(), 0u);
    EXPECT_LT(e.robust->inlier_rotation_median_deg, 0.05);
    EXPECT_LT(e.robust->inlier_rotation_max_deg, 0.2);
    double mean_error = 0;
    for (const auto& [id, p] : model.points3D) {
      EXPECT_GE(p.track.size(), 2u);
      mean_error += p.error;
    }
    EXPECT_LT(mean_error / model.points3D.size(), 1.0);
    EXPECT_GT(ReadScan(in.paths.output_path + "/0/lidar_cloud.ply").size(), 1000u);
    const auto report = nlohmann::json::parse(test::ReadFileToString(in.paths.output_path + "/report.json"));
    EXPECT_EQ(report["models"][0]["num_images"], 2 * n);
    EXPECT_EQ(report["stages"]["stations and relative motions"]["num_stations"], n);
    EXPECT_FALSE(fs::exists(in.paths.output_path + "/.0.writing"));
  }
}

// A station without a scan is still placed (its motions are kept by the grid
// check and pass the cycle check); the warning names it.
TEST(LidarMapper, StationWithoutScanIsPlacedWithAWarning) {
  TempDir dir;
  const GeneratedInput in = Generate(dir, synth::Trajectory::kCorridor, 5, 8, {3});
  std::ostringstream out, err;
  ASSERT_EQ(RunLidarMapper(in.paths, LidarMapperOptions(), out, err), 0) << err.str();
  EXPECT_THAT(err.str(), HasSubstr("station 000003: no LiDAR scan"));
  const SparseModel model = ReadSparseModel(in.paths.output_path + "/0");
  EXPECT_EQ(model.images.size(), 16u);
}

TEST(LidarMapper, BadInputIsNamedAndNothingIsWritten) {
  TempDir dir;
  const GeneratedInput in = Generate(dir, synth::Trajectory::kCorridor, 6, 4);
  LidarMapperPaths paths = in.paths;
  std::ostringstream out, err;
  paths.database_path = dir.File("nope.db");
  EXPECT_EQ(RunLidarMapper(paths, LidarMapperOptions(), out, err), 1);
  EXPECT_THAT(err.str(), HasSubstr("nope.db: database file does not exist"));
  paths = in.paths;
  paths.rig_config_path = "";
  EXPECT_EQ(RunLidarMapper(paths, LidarMapperOptions(), out, err), 2);
  EXPECT_THAT(err.str(), HasSubstr("the rig config path is empty"));
  paths = in.paths;
  paths.lidar_path = dir.File("database.db");  // a file, not a folder
  EXPECT_EQ(RunLidarMapper(paths, LidarMapperOptions(), out, err), 1);
  EXPECT_THAT(err.str(), HasSubstr("database.db"));
  LidarMapperOptions bad;
  bad.triangulation.min_num_views = 1;
  EXPECT_EQ(RunLidarMapper(in.paths, bad, out, err), 2);
  EXPECT_FALSE(fs::exists(in.paths.output_path + "/0"));
  // An output folder that holds a model already is not overwritten.
  fs::create_directories(in.paths.output_path + "/0");
  test::WriteStringToFile(in.paths.output_path + "/0/cameras.bin", "mine");
  EXPECT_EQ(RunLidarMapper(in.paths, LidarMapperOptions(), out, err), 1);
  EXPECT_THAT(err.str(), HasSubstr("already holds a model"));
  EXPECT_EQ(test::ReadFileToString(in.paths.output_path + "/0/cameras.bin"), "mine");
}

// The output folder is judged before any work: a file in its place, or a
// folder holding any earlier run's output (a report, a model of another
// number), fails at once and is left as it was; a run that fails leaves no
// empty folder of its own behind. Before, only OUT/0 was looked at: a stale
// OUT/1 stayed beside the new OUT/0 and report.json was overwritten, and a
// file in OUT's place failed after the whole computation.
TEST(LidarMapper, TheOutputFolderIsJudgedBeforeTheWork) {
  test::TempDir dir;
  std::string error;
  test::WriteStringToFile(dir.File("a_file"), "mine");
  EXPECT_FALSE(CheckOutputFolder(dir.File("a_file"), &error));
  EXPECT_THAT(error, HasSubstr("a_file: exists and is not a folder"));
  EXPECT_EQ(test::ReadFileToString(dir.File("a_file")), "mine");
  for (const std::string stale : {"report.json", "1", "12", ".3.writing"}) {
    const std::string out = dir.File("out_" + std::to_string(stale.size()) + stale.substr(0, 1));
    fs::create_directories(out);
    test::WriteStringToFile(out + "/" + stale, "old");
    EXPECT_FALSE(CheckOutputFolder(out, &error)) << stale;
    EXPECT_THAT(error, HasSubstr(stale.front() == '.'
                                     ? "holds " + stale + ", the unfinished model of an "
                                       "interrupted run"
                                     : "already holds a model or a report (" + stale + ")"));
    EXPECT_EQ(test::ReadFileToString(out + "/" + stale), "old");
  }
  // Other files do not count; a missing folder is created; nothing is left
  // of the write test.
  fs::create_directories(dir.File("notes"));
  test::WriteStringToFile(dir.File("notes/readme.txt"), "x");
  EXPECT_TRUE(CheckOutputFolder(dir.File("notes"), &error)) << error;
  EXPECT_TRUE(CheckOutputFolder(dir.File("new/deeper"), &error)) << error;
  EXPECT_TRUE(fs::is_directory(dir.File("new/deeper")));
  EXPECT_TRUE(fs::is_empty(dir.File("new/deeper")));
  // Through the mapper: a missing database fails and takes away the folder
  // it created, not one that was there.
  LidarMapperPaths paths;
  paths.database_path = dir.File("no.db");
  paths.rig_config_path = dir.File("no_rig.json");
  paths.output_path = dir.File("fresh");
  std::ostringstream out, err;
  EXPECT_EQ(RunLidarMapper(paths, LidarMapperOptions(), out, err), 1);
  EXPECT_FALSE(fs::exists(dir.File("fresh")));
  paths.output_path = dir.File("notes");
  EXPECT_EQ(RunLidarMapper(paths, LidarMapperOptions(), out, err), 1);
  EXPECT_TRUE(fs::exists(dir.File("notes/readme.txt")));
}

// The program: `colmap_lidar_mapper` with the flags, and a model COLMAP's
// own model_analyzer counts as we wrote it.
// The program itself on bad input: each case names the flag, file or folder
// and exits non-zero, and no model appears.
TEST(LidarMapper, ProgramNamesBadInputAndExitsNonZero) {
  TempDir dir;
  const GeneratedInput in = Generate(dir, synth::Trajectory::kCorridor, 7, 4);
  const std::string exe = COLMAP_LIDAR_MAPPER_EXE;
  auto run = [&](const std::string& database, const std::string& lidar, const std::string& rig) {
    return test::RunCommand(exe + " --database_path " + database + " --lidar_path " + lidar +
                            " --rig_config " + rig + " --output_path " + in.paths.output_path +
                            " --num_threads 2");
  };
  test::CommandResult r = test::RunCommand(exe);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--database_path is required"));
  r = run(dir.File("missing.db"), in.paths.lidar_path, in.paths.rig_config_path);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("missing.db: database file does not exist"));
  r = run(in.paths.database_path, in.paths.lidar_path, dir.File("missing.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("missing.json: cannot open rig config"));
  r = run(in.paths.database_path, dir.File("no_scans"), in.paths.rig_config_path);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("no_scans: not a folder"));
  // A rig whose image prefixes fit no image of the database.
  std::string rig_text = test::ReadFileToString(in.paths.rig_config_path);
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"left/", "cam0/"},
                                 {"right/", "cam1/"}}) {
    rig_text.replace(rig_text.find(from), from.size(), to);
  }
  test::WriteStringToFile(dir.File("other_rig.json"), rig_text);
  r = run(in.paths.database_path, in.paths.lidar_path, dir.File("other_rig.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr("no database image starts with an image_prefix of the rig config"));
  EXPECT_FALSE(fs::exists(in.paths.output_path + "/0"));
  // Scans missing for some stations: a warning naming them, and the model.
  fs::remove(in.paths.lidar_path + "/" + in.world.stations[1].name + ".pcd");
  r = run(in.paths.database_path, in.paths.lidar_path, in.paths.rig_config_path);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr(in.world.stations[1].name));
  EXPECT_TRUE(fs::exists(in.paths.output_path + "/0/images.bin"));
}

// --random_seed: 0 (the default) keeps each stage's own seed, so two such
// runs give the same model (to round-off: two threads sum in either
// order); another seed draws other RANSAC samples and key points, and
// gives another model within a centimetre of the truth too.
TEST(LidarMapper, ProgramRandomSeedChangesTheDrawsAndKeepsTheModelNearTheTruth) {
  TempDir dir;
  const GeneratedInput in = Generate(dir, synth::Trajectory::kCorridor, 5, 5);
  auto run = [&](const std::string& output, const std::string& seed) {
    const test::CommandResult r = test::RunCommand(
        std::string(COLMAP_LIDAR_MAPPER_EXE) + " --database_path " + in.paths.database_path +
        " --lidar_path " + in.paths.lidar_path + " --rig_config " + in.paths.rig_config_path +
        " --output_path " + dir.File(output) + " --num_threads 2" +
        (seed.empty() ? "" : " --random_seed " + seed));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return ReadSparseModel(dir.File(output + "/0"));
  };
  const SparseModel first = run("default", ""), zero = run("zero", "0"), seven = run("seven", "7");
  // The largest difference of a camera centre between two runs.
  auto largest_difference = [](const SparseModel& a, const SparseModel& b) {
    double largest = 0;
    for (const auto& [id, image] : a.images) {
      if (b.images.count(id) == 0) return 1e9;
      largest = std::max(largest, (image.cam_from_world.Inverse().translation -
                                   b.images.at(id).cam_from_world.Inverse().translation)
                                      .norm());
    }
    return largest;
  };
  ASSERT_EQ(first.images.size(), 10u);
  EXPECT_LT(largest_difference(first, zero), 1e-9);
  EXPECT_GT(largest_difference(first, seven), 1e-6) << "the seed changed no draw";
  for (const SparseModel* model : {&first, &seven}) {
    const ModelEvaluation e = EvaluateModel(*model, in.truth, std::nullopt, std::nullopt);
    ASSERT_TRUE(e.rigid.has_value()) << e.alignment_failure;
    PrintAccuracy(e);
    // 7.0 and 1.2 mm on this five-station corridor: the draws matter at the
    // millimetre here.
    EXPECT_LT(e.rigid->ate_rmse_m, 0.01);
  }
}

TEST(LidarMapper, ProgramRunsAndColmapReadsTheModel) {
  TempDir dir;
  const GeneratedInput in = Generate(dir, synth::Trajectory::kCorridor, 8, 6);
  const test::CommandResult r = test::RunCommand(
      std::string(COLMAP_LIDAR_MAPPER_EXE) + " --database_path " + in.paths.database_path +
      " --lidar_path " + in.paths.lidar_path + " --rig_config " + in.paths.rig_config_path +
      " --output_path " + in.paths.output_path + " --num_threads 2 --Output.type TXT");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(in.paths.output_path + "/0/images.txt"));
  const SparseModel model = ReadSparseModel(in.paths.output_path + "/0");
  const std::string colmap = test::ColmapExecutable();
  if (colmap.empty()) {
    GTEST_SKIP() << "colmap is not installed; the model was read back only by our reader";
  }
  const test::CommandResult analyzer = test::RunCommand(
      std::string(test::kColmapEnv) + colmap + " model_analyzer --path " + in.paths.output_path + "/0");
  ASSERT_EQ(analyzer.exit_code, 0) << analyzer.err;
  const std::string text = analyzer.out + analyzer.err;
  EXPECT_THAT(text, HasSubstr("Registered images: " + std::to_string(model.images.size())));
  EXPECT_THAT(text, HasSubstr("Points: " + std::to_string(model.points3D.size())));
}

// --Output.rigs_and_frames 1: one stereo rig (the left camera its reference,
// the right one at the refined right_from_left, near the truth) and one
// frame per station whose poses give every image's pose; binary and text;
// COLMAP 3.8 still reads the folder.
TEST(LidarMapper, RigsAndFramesDescribeTheStereoRigAndOneFramePerStation) {
  TempDir dir;
  const GeneratedInput in = Generate(dir, synth::Trajectory::kCorridor, 11, 6);
  WriteSparseModel(in.truth, dir.File("ground_truth"), ModelFormat::kText);
  for (const std::string type : {"BIN", "TXT"}) {
    SCOPED_TRACE(type);
    const std::string output = dir.File("out_" + type);
    const test::CommandResult r = test::RunCommand(
        std::string(COLMAP_LIDAR_MAPPER_EXE) + " --database_path " + in.paths.database_path +
        " --lidar_path " + in.paths.lidar_path + " --rig_config " + in.paths.rig_config_path +
        " --output_path " + output + " --num_threads 2 --Output.rigs_and_frames 1 --Output.type " +
        type + " --ground_truth_path " + dir.File("ground_truth"));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    // The run's report.html: one top view, the trajectory over the truth.
    EXPECT_THAT(r.out, HasSubstr("report: " + output + "/report.html"));
    const std::string html = test::ReadFileToString(output + "/report.html");
    EXPECT_EQ(html.rfind("<!DOCTYPE html>\n<!-- colmap-lidar report -->\n", 0), 0u);
    EXPECT_THAT(html, HasSubstr("<figure class=\"model\">"));
    EXPECT_THAT(html, HasSubstr("<figure class=\"trajectory\">"));
    EXPECT_THAT(html, HasSubstr("over the ground truth (dashed) after the robust similarity"));
    const auto report = nlohmann::json::parse(test::ReadFileToString(output + "/report.json"));
    EXPECT_EQ(report["models"][0]["stations"].size(), 6u);
    EXPECT_GE(report["models"][0]["pose_graph_edges"].size(), 5u);
    const std::string ext = type == "BIN" ? ".bin" : ".txt";
    EXPECT_TRUE(fs::exists(output + "/0/rigs" + ext));
    EXPECT_TRUE(fs::exists(output + "/0/frames" + ext));
    const SparseModel model = ReadSparseModel(output + "/0");
    ASSERT_EQ(model.rigs.size(), 1u);
    const Rig& rig = model.rigs.front();
    ASSERT_EQ(rig.sensors.size(), 1u);
    std::set<uint32_t> left_cameras, right_cameras;
    for (const auto& [id, image] : model.images) {
      (image.name.rfind("left/", 0) == 0 ? left_cameras : right_cameras).insert(image.camera_id);
    }
    EXPECT_EQ(left_cameras, std::set<uint32_t>{rig.ref_camera_id});
    EXPECT_EQ(right_cameras, std::set<uint32_t>{rig.sensors[0].camera_id});
    const Rigid3d right_from_left = rig.sensors[0].sensor_from_rig;
    EXPECT_LT((right_from_left.translation - in.world.right_from_left.translation).norm(), 1e-3);
    EXPECT_LT(RotationDistanceDeg(right_from_left.rotation, in.world.right_from_left.rotation),
              0.05);
    ASSERT_EQ(model.frames.size(), 6u);
    std::set<uint32_t> framed;
    for (const Frame& frame : model.frames) {
      EXPECT_EQ(frame.rig_id, rig.rig_id);
      ASSERT_EQ(frame.image_ids.size(), 2u);
      for (uint32_t id : frame.image_ids) {
        framed.insert(id);
        const Image& image = model.images.at(id);
        const Rigid3d expected = image.camera_id == rig.ref_camera_id
                                     ? frame.rig_from_world
                                     : right_from_left * frame.rig_from_world;
        EXPECT_LT((image.cam_from_world.translation - expected.translation).norm(), 1e-6)
            << image.name;
        EXPECT_LT(RotationDistanceDeg(image.cam_from_world.rotation, expected.rotation), 1e-4)
            << image.name;
      }
      // A frame holds one station: its left and right image.
      const Image& a = model.images.at(frame.image_ids[0]);
      const Image& b = model.images.at(frame.image_ids[1]);
      EXPECT_EQ(a.name.substr(a.name.find('/')), b.name.substr(b.name.find('/')));
    }
    EXPECT_EQ(framed.size(), model.images.size());
    const std::string colmap = test::ColmapExecutable();
    if (colmap.empty()) {
      GTEST_SKIP() << "colmap is not installed; the model was read back only by our reader";
    }
    const test::CommandResult analyzer = test::RunCommand(
        std::string(test::kColmapEnv) + colmap + " model_analyzer --path " + output + "/0");
    ASSERT_EQ(analyzer.exit_code, 0) << analyzer.err;
    EXPECT_THAT(analyzer.out + analyzer.err,
                HasSubstr("Registered images: " + std::to_string(model.images.size())));
  }
}

// A generated corridor dataset for the tests that run COLMAP on it:
// DIR/dataset, `args` added to colmap_lidar_synth's; its path.
std::string MakeCorridorDataset(const TempDir& dir, const std::string& args) {
  const std::string dataset = dir.File("dataset");
  const std::string tools = COLMAP_LIDAR_TOOLS_DIR;
  const test::CommandResult r = test::RunCommand(
      tools + "/colmap_lidar_synth --output_path " + dataset + " --trajectory corridor " + args +
      " --num_threads 2");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return dataset;
}

// `automatic` on a generated dataset, through COLMAP's real extraction and
// the matching of the pairs chosen from the scans (the default): only the
// listed pairs matched, every image registered, metric, at the true poses.
TEST(Automatic, ColmapMatchingThenThePipelineOnAGeneratedDataset) {
  const std::string colmap = test::ColmapExecutable();
  if (colmap.empty()) GTEST_SKIP() << "colmap is not installed";
  TempDir dir;
  const std::string dataset =
      MakeCorridorDataset(dir, "--num_stations 6 --seed 11 --width 640 --height 480");
  if (HasFailure()) return;
  const std::string command = std::string(test::kColmapEnv) + COLMAP_LIDAR_MAPPER_EXE +
                              " automatic --dataset_path " + dataset +
                              " --max_num_features 1500 --num_threads 2";
  const test::CommandResult r = test::RunCommand(command);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_THAT(r.out, HasSubstr("COLMAP feature extraction and matching (pairs: scans)"));
  EXPECT_THAT(r.out, HasSubstr(dataset + "/sparse/0: 12 images"));
  const std::string list_path = dataset + "/database.db.pairs.txt";
  EXPECT_THAT(r.out, HasSubstr("match list: "));
  std::ifstream list(list_path);
  std::set<std::pair<std::string, std::string>> listed;
  for (std::string a, b; list >> a >> b;) listed.insert({a, b});
  EXPECT_GE(listed.size(), 6u + 4u * 5u) << "each stereo pair and the five consecutive pairs";
  {
    const Database db = Database::Open(dataset + "/database.db");
    std::map<uint32_t, std::string> names;
    for (const DatabaseImage& image : db.ReadAllImages()) names[image.image_id] = image.name;
    const std::vector<TwoViewGeometryRow> rows = db.ReadAllTwoViewGeometries();
    EXPECT_GE(rows.size(), 6u);
    for (const TwoViewGeometryRow& row : rows) {
      const std::string a = names.at(row.image_id1), b = names.at(row.image_id2);
      EXPECT_EQ(listed.count({a, b}) + listed.count({b, a}), 1u) << a << " " << b;
    }
  }
  const ModelEvaluation e = EvaluateModel(ReadSparseModel(dataset + "/sparse/0"),
                                          ReadSparseModel(dataset + "/ground_truth"),
                                          std::nullopt, std::nullopt);
  EXPECT_EQ(e.num_registered, 12u);
  ASSERT_TRUE(e.similarity.has_value()) << e.alignment_failure;
  EXPECT_LT(e.similarity->ate_rmse_m, 0.02);
  EXPECT_LT(e.similarity->scale_error, 0.01);
  // The image check ran on COLMAP's keypoints and descriptors, and the
  // correct model contradicts neither its scans nor its images.
  EXPECT_THAT(r.out, HasSubstr("by the image check"));
  const auto report =
      nlohmann::json::parse(test::ReadFileToString(dataset + "/sparse/report.json"));
  const auto& model = report["models"][0];
  EXPECT_GT(model["image_contradictions"]["num_station_pairs_checked"].get<int>(), 0);
  EXPECT_EQ(model["image_contradictions"]["num_contradicting"].get<int>(), 0);
  EXPECT_EQ(model["lidar_contradictions"]["num_contradicting"].get<int>(), 0);
  EXPECT_THAT(r.err, Not(HasSubstr("contradicts")));
  // Again: the database is reused and the model is not overwritten.
  const test::CommandResult again = test::RunCommand(command);
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_THAT(again.out, HasSubstr("using the existing"));
  EXPECT_THAT(again.err, HasSubstr("already holds a model"));
  // Not a dataset.
  const test::CommandResult bad =
      test::RunCommand(std::string(COLMAP_LIDAR_MAPPER_EXE) + " automatic --dataset_path " + dir.File("nothing"));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_THAT(bad.err, HasSubstr("nothing/images does not exist"));
}

// The pair selection needs the scans: without DATASET/lidar, `automatic`
// stops before COLMAP runs (no database made) and says how to go on
// without; `--pair_selection none` is extraction alone, which
// extract_and_match does and automatic refuses.
TEST(Automatic, PairSelectionFromScansNeedsTheScansAndSaysHowToDoWithout) {
  const std::string colmap = test::ColmapExecutable();
  if (colmap.empty()) GTEST_SKIP() << "colmap is not installed";
  TempDir dir;
  const std::string dataset =
      MakeCorridorDataset(dir, "--num_stations 3 --seed 4 --width 256 --height 192"
                               " --lidar_motor_steps 2");
  if (HasFailure()) return;
  std::filesystem::rename(dataset + "/lidar", dir.File("scans"));
  const std::string mapper = std::string(test::kColmapEnv) + COLMAP_LIDAR_MAPPER_EXE;
  test::CommandResult r =
      test::RunCommand(mapper + " automatic --dataset_path " + dataset + " --num_threads 2");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_THAT(r.err, HasSubstr(dataset + "/lidar: no scan folder"));
  EXPECT_THAT(r.err, HasSubstr("--pair_selection exhaustive"));
  EXPECT_FALSE(std::filesystem::exists(dataset + "/database.db"));
  r = test::RunCommand(mapper + " automatic --pair_selection none --dataset_path " + dataset);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("extracts features only"));
  r = test::RunCommand(mapper + " automatic --pair_selection all --dataset_path " + dataset);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--pair_selection"));
  r = test::RunCommand(mapper + " extract_and_match --pair_selection none --max_num_features 500"
                       " --num_threads 2 --dataset_path " + dataset);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto counts = nlohmann::json::parse(r.out.substr(r.out.find('{')));
  EXPECT_EQ(counts["num_images"], 6);
  EXPECT_GT(counts["num_keypoints"].get<int>(), 6 * 100);
  EXPECT_EQ(counts["num_matched_pairs"], 0);
  EXPECT_FALSE(std::filesystem::exists(dataset + "/database.db.pairs.txt"));
}

// Issue 14, class 6: extract_and_match killed during COLMAP's extraction
// left DATASET/database.db half-made, which `automatic` then took as a
// finished database and extract_and_match refused. The database is now built
// as database.db.partial and renamed once matched; the next run removes the
// partial one and makes it whole.
TEST(ExtractAndMatch, AKilledRunLeavesNoDatabaseAndTheNextRunMakesItWhole) {
  const std::string colmap = test::ColmapExecutable();
  if (colmap.empty()) GTEST_SKIP() << "colmap is not installed";
  TempDir dir;
  const std::string dataset =
      MakeCorridorDataset(dir, "--num_stations 3 --seed 9 --width 640 --height 480"
                               " --lidar_motor_steps 2");
  if (HasFailure()) return;
  const std::string database = dataset + "/database.db";
  const std::string command = std::string(test::kColmapEnv) + COLMAP_LIDAR_MAPPER_EXE +
                              " extract_and_match --pair_selection exhaustive"
                              " --max_num_features 500 --num_threads 1 --dataset_path " + dataset;
  // Killed (with COLMAP, its child) as soon as the database file exists.
  const test::CommandResult killed = test::RunCommand(
      "setsid env " + command + " > /dev/null 2>&1 & pid=$!; "
      "for i in $(seq 1 1000); do [ -e " + database + " ] || [ -e " + database + ".partial ] && "
      "break; sleep 0.02; done; kill -9 -$pid; wait $pid; echo killed");
  ASSERT_THAT(killed.out, HasSubstr("killed"));
  EXPECT_FALSE(std::filesystem::exists(database));
  EXPECT_TRUE(std::filesystem::exists(database + ".partial"));
  const test::CommandResult again = test::RunCommand(command);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_THAT(again.out, HasSubstr("removing " + database + ".partial"));
  EXPECT_FALSE(std::filesystem::exists(database + ".partial"));
  const auto counts = nlohmann::json::parse(again.out.substr(again.out.find('{')));
  EXPECT_EQ(counts["num_images"], 6);
  EXPECT_EQ(counts["num_matched_pairs"], 15);
  EXPECT_TRUE(std::filesystem::exists(database + ".feature_extractor.log"));
}

// lidar_from_rig starts 5 cm / 2 degrees off (rig.json) and comes back
// within 1 cm / 0.2 degrees. On a corridor the stations barely turn, so the
// LiDAR residuals alone leave the extrinsic loose (hand-eye calibration needs
// turns); without the joint residuals it comes out worse, as the paper
// reports.
TEST(LidarMapper, PerturbedExtrinsicIsRecoveredAndJointObservationsMatterOnACorridor) {
  for (uint32_t seed : {4u, 12u}) {
    SCOPED_TRACE("corridor seed " + std::to_string(seed));
    TempDir dir;
    GeneratedInput in = Generate(dir, synth::Trajectory::kCorridor, seed, 10, {}, 0.05, 2.0);
    auto extrinsic_error = [&](const std::string& out_path, double* deg) {
      const RigConfig refined = ReadRigConfig(out_path + "/0/rig.json");
      const Rigid3d diff = *refined.lidar_from_rig * in.world.lidar_from_rig.Inverse();
      *deg = diff.rotation.angularDistance(Eigen::Quaterniond::Identity()) * 180 / M_PI;
      return (refined.lidar_from_rig->translation - in.world.lidar_from_rig.translation).norm();
    };
    const RigConfig start = ReadRigConfig(in.paths.rig_config_path);
    EXPECT_NEAR((start.lidar_from_rig->translation - in.world.lidar_from_rig.translation).norm(),
                0.05, 1e-9);
    LidarMapperOptions options;
    options.num_threads = 2;
    std::ostringstream out, err;
    ASSERT_EQ(RunLidarMapper(in.paths, options, out, err), 0) << err.str();
    double with_deg = 0;
    const double with_m = extrinsic_error(in.paths.output_path, &with_deg);
    std::cout << "with joint observations: " << with_m << " m, " << with_deg << " deg\n";
    EXPECT_LT(with_m, 0.01);
    EXPECT_LT(with_deg, 0.2);
    const ModelEvaluation e = EvaluateModel(ReadSparseModel(in.paths.output_path + "/0"), in.truth,
                                            std::nullopt, std::nullopt);
    ASSERT_TRUE(e.rigid.has_value());
    EXPECT_LT(e.rigid->ate_rmse_m, 0.01);
    // The calibration test found the refined extrinsic fitting far better
    // than rig.json's (a kind's median lower by more than half) and kept it.
    const auto report =
        nlohmann::json::parse(test::ReadFileToString(in.paths.output_path + "/report.json"));
    int tests = 0;
    for (const auto& [stage, model] : ModelReports(report)) {
      const nlohmann::json& test = (*model)["lidar_from_rig_calibration_test"];
      if (test.is_null()) continue;
      ++tests;
      EXPECT_TRUE(test["refined_kept"].get<bool>()) << stage << ": " << test.dump();
      EXPECT_GT(test["gain"].get<double>(), 0.5) << stage << ": " << test.dump();
    }
    EXPECT_GE(tests, 1);
    EXPECT_THAT(out.str(), HasSubstr("the refined one fits better, kept"));

    options.refinement.bundle.use_joint = false;
    in.paths.output_path = dir.File("out_without_joint");
    std::ostringstream out2, err2;
    ASSERT_EQ(RunLidarMapper(in.paths, options, out2, err2), 0) << err2.str();
    double without_deg = 0;
    const double without_m = extrinsic_error(in.paths.output_path, &without_deg);
    std::cout << "without joint observations: " << without_m << " m, " << without_deg
              << " deg\n";
    // Worse: how far the extrinsic's error moves a LiDAR point 5 m away.
    auto at_5m = [](double m, double deg) { return m + 5.0 * deg * M_PI / 180; };
    EXPECT_GT(without_deg, with_deg);
    EXPECT_GT(at_5m(without_m, without_deg), 1.2 * at_5m(with_m, with_deg));
  }
}

// From 5 cm / 2 degrees off on the loop and the sparse loop (and two
// seeds each) the extrinsic comes back within 1 cm / 0.2 degree: the two
// kinds of LiDAR residual agree on a wrong calibration, so the cross-check
// holds nothing (report.json's residual_kinds_disagree is empty), every
// direction is observed, and each half of the scans alone asks for the
// whole correction (halves_of_the_scans). The sparse loop of seed 5
// rejects all but one motion with the wrong extrinsic: a first model of two
// stations refines it (ASolveThatFitsNothingBetterIsUndone).
TEST(LidarMapper, APerturbedExtrinsicIsRecoveredOnLoopsAndTheCrossCheckHoldsNothing) {
  for (const auto& [trajectory, seed] : std::vector<std::pair<synth::Trajectory, uint32_t>>{
           {synth::Trajectory::kLoop, 3u},
           {synth::Trajectory::kLoop, 14u},
           {synth::Trajectory::kSparse, 5u},
           {synth::Trajectory::kSparse, 9u}}) {
    SCOPED_TRACE((trajectory == synth::Trajectory::kLoop ? "loop, seed " : "sparse, seed ") +
                 std::to_string(seed));
    TempDir dir;
    GeneratedInput in = Generate(dir, trajectory, seed, 10, {}, 0.05, 2.0);
    LidarMapperOptions options;
    options.num_threads = 2;
    std::ostringstream out, err;
    ASSERT_EQ(RunLidarMapper(in.paths, options, out, err), 0) << err.str();
    const RigConfig refined = ReadRigConfig(in.paths.output_path + "/0/rig.json");
    const Rigid3d diff = *refined.lidar_from_rig * in.world.lidar_from_rig.Inverse();
    const double deg = diff.rotation.angularDistance(Eigen::Quaterniond::Identity()) * 180 / M_PI;
    const double m = (refined.lidar_from_rig->translation - in.world.lidar_from_rig.translation).norm();
    std::cout << "extrinsic after: " << m << " m, " << deg << " deg\n";
    EXPECT_LT(m, 0.01);
    EXPECT_LT(deg, 0.2);
    const nlohmann::json report =
        nlohmann::json::parse(test::ReadFileToString(in.paths.output_path + "/report.json"));
    for (const auto& [stage, model_report] : ModelReports(report)) {
      const nlohmann::json& model = *model_report;
      if (!model.contains("lidar_from_rig_observability")) continue;
      const nlohmann::json& o = model["lidar_from_rig_observability"];
      ASSERT_TRUE(o.is_object()) << stage;
      EXPECT_TRUE(o["residual_kinds_disagree"].empty()) << stage << ": " << o.dump();
      std::cout << stage << ": " << model["num_stations"] << " stations\n";
      // Two stations are one motion of the rig: the extrinsic's translation
      // along that motion's rotation axis is not observed (hand-eye
      // calibration needs two motions about different axes), and the
      // sparse loop's seed 5 has such a first model.
      if (model["num_stations"].get<int>() < 3) continue;
      EXPECT_TRUE(o["held"].empty()) << stage << ": " << o.dump();
      // Each half of the scans alone asks for the whole correction.
      const nlohmann::json& h = o["halves_of_the_scans"];
      if (model["num_stations"].get<int>() < 4) continue;  // no halves to compare
      ASSERT_TRUE(h.is_object()) << stage << ": " << o.dump();
      std::cout << stage << ": halves of the scans " << h.dump() << "\n";
      const double change = h["change_sigmas"].get<double>();
      EXPECT_GT(change, 1.0) << h.dump();
      for (const std::string half : {"first_half", "second_half"}) {
        EXPECT_NEAR(h[half + "_sigmas"].get<double>(), change,
                    3 * h[half + "_sigma"].get<double>() + 0.1 * change)
            << half << ": " << h.dump();
      }
    }
    EXPECT_THAT(err.str(), Not(HasSubstr("LiDAR-LiDAR residuals put"))) << err.str();
  }
}

// The sparse loop of seed 5 from 5 cm / 2 degrees off, with every plane no
// rougher than 2 cm (max_plane_rms 0.02, the scans' own limit off): the
// wrong extrinsic leaves one valid motion, and the two-station model it
// makes refines the extrinsic. Its second round's solve ends with every
// median residual higher (the camera's 0.50 -> 1.5 px) and the extrinsic
// pulled far off; undone, the extrinsic comes back within a centimetre.
// Kept (max_solve_camera_median_increase 0), the pull test holds two
// directions at rig.json's wrong value and the validation again keeps no
// motion: the run ends with nothing to reconstruct (with the holds not
// released after the calibration test, min_extrinsic_fit_gain_to_release_holds
// 0: released, they let the run recover). One thread: with two, such a
// chaotic run's round-off can decide the outcome.
TEST(LidarMapper, ASolveThatFitsNothingBetterIsUndone) {
  TempDir dir;
  GeneratedInput in = Generate(dir, synth::Trajectory::kSparse, 5, 10, {}, 0.05, 2.0);
  LidarMapperOptions options;
  options.num_threads = 1;
  options.planes.max_plane_rms = 0.02;
  options.planes.max_plane_rms_quantile = 1;
  in.paths.output_path = dir.File("undone");
  std::ostringstream out, err;
  ASSERT_EQ(RunLidarMapper(in.paths, options, out, err), 0) << err.str();
  const RigConfig refined = ReadRigConfig(in.paths.output_path + "/0/rig.json");
  const double error_m =
      (refined.lidar_from_rig->translation - in.world.lidar_from_rig.translation).norm();
  std::cout << "undone: " << error_m << " m\n";
  EXPECT_LT(error_m, 0.01);
  EXPECT_THAT(out.str(), HasSubstr("fitted nothing better")) << out.str();
  const nlohmann::json report =
      nlohmann::json::parse(test::ReadFileToString(in.paths.output_path + "/report.json"));
  int undone_rounds = 0;
  for (const auto& [stage, model] : ModelReports(report)) {
    ASSERT_TRUE(model->contains("undone_round")) << stage << ": " << model->dump();
    const nlohmann::json& u = (*model)["undone_round"];
    if (u.is_null()) continue;
    ++undone_rounds;
    EXPECT_GE(u["round"].get<int>(), 2) << u.dump();
    EXPECT_GT(u["after"]["camera_px"]["median"].get<double>(),
              1.05 * u["before"]["camera_px"]["median"].get<double>())
        << u.dump();
  }
  EXPECT_GE(undone_rounds, 1);

  options.refinement.max_solve_camera_median_increase = 0;
  options.refinement.min_extrinsic_fit_gain_to_release_holds = 0;
  in.paths.output_path = dir.File("kept");
  std::ostringstream kept_out, kept_err;
  EXPECT_EQ(RunLidarMapper(in.paths, options, kept_out, kept_err), 1) << kept_out.str();
  EXPECT_THAT(kept_err.str(), HasSubstr("nothing to reconstruct")) << kept_err.str();
  EXPECT_THAT(kept_out.str(), Not(HasSubstr("fitted nothing better")));
}

// The loop of seed 14 from 5 cm / 2 degrees off, every key point of its
// scans used (max_key_points_per_scan 2000, not 400) and joint planes as
// rough as max_plane_rms allows (max_plane_rms_quantile 1; with the scans'
// own limit the second pass's hold costs the images 4.8%, is kept, and the
// extrinsic ends 3.5 cm off: docs/BENCHMARKS.md): in the second pass
// the cross-check holds two directions where the LiDAR-LiDAR residuals,
// not the calibration, are in error; the images pay for it (camera RMS up
// by about 10%), the holds are released and the extrinsic comes back
// within a centimetre. Not released for the images
// (max_hold_camera_rms_increase 0), the holds stay until the calibration
// test finds rig.json's value fitting far worse than the refined one; then
// they are released (min_extrinsic_fit_gain_to_release_holds) and the
// rounds run again: within a centimetre too. Never released (both 0), the
// holds leave it several centimetres off.
TEST(LidarMapper, HoldsTheImagesPayForAreReleased) {
  TempDir dir;
  GeneratedInput in = Generate(dir, synth::Trajectory::kLoop, 14, 10, {}, 0.05, 2.0);
  double error_m[3] = {0, 0, 0};
  const char* names[3] = {"released for the images", "released after the calibration test",
                          "kept"};
  for (int kept = 0; kept < 3; ++kept) {
    SCOPED_TRACE(names[kept]);
    LidarMapperOptions options;
    options.num_threads = 2;
    options.refinement.max_key_points_per_scan = 2000;
    options.planes.max_plane_rms_quantile = 1;
    if (kept >= 1) options.refinement.max_hold_camera_rms_increase = 0;
    if (kept == 2) options.refinement.min_extrinsic_fit_gain_to_release_holds = 0;
    in.paths.output_path = dir.File("out" + std::to_string(kept));
    std::ostringstream out, err;
    ASSERT_EQ(RunLidarMapper(in.paths, options, out, err), 0) << err.str();
    const RigConfig refined = ReadRigConfig(in.paths.output_path + "/0/rig.json");
    error_m[kept] =
        (refined.lidar_from_rig->translation - in.world.lidar_from_rig.translation).norm();
    std::cout << names[kept] << ": " << error_m[kept] << " m\n";
    const nlohmann::json report =
        nlohmann::json::parse(test::ReadFileToString(in.paths.output_path + "/report.json"));
    size_t released = 0;
    int released_after_test = 0;
    for (const auto& [stage, model] : ModelReports(report)) {
      if (!model->contains("lidar_from_rig_observability")) continue;
      const nlohmann::json& o = (*model)["lidar_from_rig_observability"];
      if (o.is_object()) released += o["holds_released_for_the_images"].size();
      released_after_test += (*model)["holds_released_after_calibration_test"].get<int>();
    }
    if (kept == 0) {
      EXPECT_THAT(out.str(), HasSubstr("cost the images")) << out.str();
      EXPECT_GE(released, 1u);
    } else {
      EXPECT_THAT(out.str(), Not(HasSubstr("cost the images")));
      EXPECT_EQ(released, 0u);
    }
    if (kept == 1) {
      EXPECT_GE(released_after_test, 1);
      EXPECT_THAT(out.str(), HasSubstr("rig.json's value is wrong")) << out.str();
      // The warnings of the holds say that they were released.
      EXPECT_THAT(err.str(), HasSubstr("then released: the calibration test found rig.json's "
                                       "value wrong"))
          << err.str();
    } else if (kept == 2) {
      EXPECT_EQ(released_after_test, 0);
    }
  }
  EXPECT_LT(error_m[0], 0.01);
  EXPECT_LT(error_m[1], 0.01);
  EXPECT_GT(error_m[2], 0.02);
}

// A corridor without pose jitter (no turn at all) and without joint
// residuals: the LiDAR alone cannot see the extrinsic's translation nor its
// rotation about the path; those directions are reported as held (log,
// report.json) and stay at rig.json's value, while the others are refined.
TEST(LidarMapper, OnAStraightCorridorTheDirectionsTheLidarCannotSeeAreHeldAndSaid) {
  TempDir dir;
  GeneratedInput in = Generate(dir, synth::Trajectory::kCorridor, 6, 8, {}, 0.03, 1.0, 0.0);
  LidarMapperOptions options;
  options.num_threads = 2;
  options.refinement.bundle.use_joint = false;
  std::ostringstream out, err;
  ASSERT_EQ(RunLidarMapper(in.paths, options, out, err), 0) << err.str();
  EXPECT_THAT(out.str(), HasSubstr("of 6 directions observed; held translation"));
  const auto report =
      nlohmann::json::parse(test::ReadFileToString(in.paths.output_path + "/report.json"));
  const nlohmann::json* observability = nullptr;
  for (const auto& [name, stage] : report["stages"].items()) {
    if (name.rfind("joint bundle adjustment", 0) == 0) {
      observability = &stage["models"][0]["lidar_from_rig_observability"];
    }
  }
  ASSERT_NE(observability, nullptr);
  ASSERT_TRUE(observability->is_object()) << report["stages"].dump();
  EXPECT_GE((*observability)["held"].size(), 3u) << observability->dump();
  EXPECT_LE((*observability)["num_directions_observed"].get<int>(), 3);
  // The translation stays where rig.json put it (3 cm from the truth).
  const RigConfig given = ReadRigConfig(in.paths.rig_config_path);
  const RigConfig refined = ReadRigConfig(in.paths.output_path + "/0/rig.json");
  EXPECT_LT((refined.lidar_from_rig->translation - given.lidar_from_rig->translation).norm(), 1e-3);
}

// Where the images see only the wall the corridor runs along (no ground,
// no pillars: the README demo's features lie almost all on its wall), the
// joint residuals fix the LiDAR's height and its place along the corridor
// only through the stations' few degrees of pitch and yaw, and each round's
// association follows the state a little: the extrinsic comes back from
// 5 cm / 2 degrees off in shrinking steps over many rounds. The rounds go
// on until a round moves it by less than half a millimetre
// (min_extrinsic_step_m); stopped after four, as they were, it was 2-3 cm
// off.
TEST(LidarMapper, OnACorridorSeenOnlyOnItsWallTheRoundsGoOnUntilTheExtrinsicSettles) {
  for (uint32_t seed : {1u, 2u}) {
    SCOPED_TRACE("corridor seed " + std::to_string(seed));
    TempDir dir;
    GeneratedInput in =
        Generate(dir, synth::Trajectory::kCorridor, seed, 12, {}, 0.05, 2.0, 1.0, true);
    auto origin_error_m = [&](const std::string& out_path, double* deg) {
      const RigConfig refined = ReadRigConfig(out_path + "/0/rig.json");
      *deg = RotationDistanceDeg(refined.lidar_from_rig->rotation, in.world.lidar_from_rig.rotation);
      return (refined.lidar_from_rig->Inverse().translation -
              in.world.lidar_from_rig.Inverse().translation)
          .norm();
    };
    LidarMapperOptions options;
    options.num_threads = 2;
    std::ostringstream out, err;
    ASSERT_EQ(RunLidarMapper(in.paths, options, out, err), 0) << err.str();
    double settled_deg = 0;
    const double settled_m = origin_error_m(in.paths.output_path, &settled_deg);
    std::cout << "rounds until settled: " << 1000 * settled_m << " mm, " << settled_deg
              << " deg from the truth\n";
    EXPECT_LT(settled_m, 0.01);
    EXPECT_LT(settled_deg, 0.2);
    // The first adjustment (from rig.json's extrinsic) took more than four
    // rounds, and its last one moved the extrinsic by less than the bound.
    const auto report =
        nlohmann::json::parse(test::ReadFileToString(in.paths.output_path + "/report.json"));
    const auto models = ModelReports(report);
    ASSERT_FALSE(models.empty());
    const nlohmann::json& first = *models.front().second;
    EXPECT_TRUE(first["rounds_settled"].get<bool>()) << first.dump();
    ASSERT_GT(first["rounds"].size(), 4u);
    EXPECT_LE(first["rounds"].back()["lidar_from_rig_step_m"].get<double>(),
              options.refinement.min_extrinsic_step_m);
    EXPECT_GT(first["rounds"].front()["lidar_from_rig_step_m"].get<double>(), 0.02);

    options.refinement.max_num_rounds = 4;
    in.paths.output_path = dir.File("out_four_rounds");
    std::ostringstream out4, err4;
    ASSERT_EQ(RunLidarMapper(in.paths, options, out4, err4), 0) << err4.str();
    double four_deg = 0;
    const double four_m = origin_error_m(in.paths.output_path, &four_deg);
    std::cout << "four rounds: " << 1000 * four_m << " mm, " << four_deg << " deg\n";
    EXPECT_THAT(out4.str(), HasSubstr("the rounds reached their limit (4"));
    EXPECT_GT(four_m, 2 * settled_m);
  }
}

}  // namespace
}  // namespace colmap_lidar
