// The colmap_lidar_mapper program, run as a user runs it.
#include <sqlite3.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include "colmap_ext/database.h"
#include "colmap_ext/sparse_model.h"
#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

using test::RunCommand;
using test::TempDir;

const std::string kMapper = COLMAP_LIDAR_MAPPER_EXE;

// A small database: 2 cameras, 3 images, keypoints, matches, geometries.
std::string MakeDatabase(const TempDir& dir) {
  const std::string path = dir.File("database.db");
  Database db = Database::Create(path);
  db.WriteCamera(Camera::FromFocalLength(CameraModelId::kPinhole, 500, 640, 480));
  db.WriteCamera(Camera::FromFocalLength(CameraModelId::kSimpleRadial, 500, 640, 480));
  for (uint32_t i = 1; i <= 3; ++i) {
    db.WriteImage({0, "left/00000" + std::to_string(i) + ".png", i == 3 ? 2u : 1u});
    db.WriteKeypoints(i, std::vector<Keypoint>(100 * i));
  }
  db.WriteMatches(1, 2, FeatureMatches(30));
  db.WriteMatches(1, 3, FeatureMatches(20));
  db.WriteMatches(2, 3, FeatureMatches(10));
  TwoViewGeometry g;
  g.config = static_cast<int>(TwoViewGeometryConfig::kCalibrated);
  g.inlier_matches = FeatureMatches(25);
  db.WriteTwoViewGeometry(1, 2, g);
  g.config = static_cast<int>(TwoViewGeometryConfig::kPlanar);
  g.inlier_matches = FeatureMatches(15);
  db.WriteTwoViewGeometry(1, 3, g);
  g.config = static_cast<int>(TwoViewGeometryConfig::kUndefined);
  g.inlier_matches.clear();
  db.WriteTwoViewGeometry(2, 3, g);
  return path;
}

TEST(MapperCli, DatabaseInfoPrintsCountsAsJson) {
  TempDir dir;
  const std::string db = MakeDatabase(dir);
  const auto result = RunCommand(kMapper + " database_info --database_path " + db);
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const nlohmann::json info = nlohmann::json::parse(result.out);
  EXPECT_EQ(info["num_cameras"], 2);
  EXPECT_EQ(info["num_images"], 3);
  EXPECT_EQ(info["num_keypoints"], 600);
  EXPECT_EQ(info["num_matched_pairs"], 3);
  EXPECT_EQ(info["num_matches"], 60);
  EXPECT_EQ(info["num_verified_pairs"], 2);
  EXPECT_EQ(info["verified_pairs_by_config"]["CALIBRATED"], 1);
  EXPECT_EQ(info["verified_pairs_by_config"]["PLANAR"], 1);
  EXPECT_EQ(info["num_inlier_matches"], 40);
  EXPECT_EQ(info["database_user_version"], 3800);
}

// Runs the command and expects a failure whose message names `file` and
// contains `problem`.
void ExpectFailure(const std::string& args, const std::string& file,
                   const std::string& problem) {
  const auto result = RunCommand(kMapper + " " + args);
  EXPECT_NE(result.exit_code, 0) << args;
  EXPECT_LT(result.exit_code, 128) << "crashed: " << args;
  EXPECT_NE(result.err.find(file), std::string::npos) << result.err;
  EXPECT_NE(result.err.find(problem), std::string::npos) << result.err;
  EXPECT_TRUE(result.out.empty()) << result.out;
}

TEST(MapperCli, BadDatabasesFailWithClearMessages) {
  TempDir dir;
  const std::string missing = dir.File("nope.db");
  ExpectFailure("database_info --database_path " + missing, missing, "does not exist");

  const std::string text = dir.File("text.db");
  test::WriteStringToFile(text, "SQLite format 3? no, just text");
  ExpectFailure("database_info --database_path " + text, text, "not a COLMAP database");

  const std::string no_tvg = MakeDatabase(dir);
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open(no_tvg.c_str(), &raw), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(raw, "DROP TABLE two_view_geometries", nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(raw);
  ExpectFailure("database_info --database_path " + no_tvg, no_tvg, "two_view_geometries");
  ExpectFailure("restore_two_view_geometries --database_path " + no_tvg, no_tvg,
                "two_view_geometries");
}

// A model of 2 cameras, 3 images and 2 points seen twice and three times.
std::string MakeModel(const TempDir& dir) {
  SparseModel model;
  Camera pinhole = Camera::FromFocalLength(CameraModelId::kPinhole, 500, 640, 480);
  pinhole.camera_id = 1;
  Camera opencv = Camera::FromFocalLength(CameraModelId::kOpenCV, 500, 640, 480);
  opencv.camera_id = 2;
  model.cameras = {{1, pinhole}, {2, opencv}};
  for (uint32_t i = 1; i <= 3; ++i) {
    Image image;
    image.image_id = i;
    image.camera_id = i == 3 ? 2 : 1;
    image.name = "left/00000" + std::to_string(i) + ".png";
    image.points2D.resize(2);
    model.images[i] = image;
  }
  Point3D a, b;
  a.error = 0.5;
  b.error = 1.5;
  a.track = {{1, 0}, {2, 0}};
  b.track = {{1, 1}, {2, 1}, {3, 1}};
  model.points3D = {{10, a}, {11, b}};
  for (const auto& [id, point] : model.points3D) {
    for (const TrackElement& el : point.track) {
      model.images[el.image_id].points2D[el.point2D_idx].point3D_id = id;
    }
  }
  const std::string path = dir.File("model");
  WriteSparseModel(model, path, ModelFormat::kBinary);
  return path;
}

TEST(MapperCli, ModelInfoPrintsCountsAsJson) {
  TempDir dir;
  const std::string model = MakeModel(dir);
  const auto result = RunCommand(kMapper + " model_info --input_path " + model);
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const nlohmann::json info = nlohmann::json::parse(result.out);
  EXPECT_EQ(info["num_cameras"], 2);
  EXPECT_EQ(info["num_images"], 3);
  EXPECT_EQ(info["num_points2D"], 6);
  EXPECT_EQ(info["num_points3D"], 2);
  EXPECT_EQ(info["num_observations"], 5);
  EXPECT_DOUBLE_EQ(info["mean_track_length"].get<double>(), 2.5);
  EXPECT_DOUBLE_EQ(info["mean_reprojection_error_px"].get<double>(), 1.0);
}

TEST(MapperCli, BadModelsFailWithClearMessages) {
  TempDir dir;
  const std::string model = MakeModel(dir);
  // Truncated images.bin.
  const std::string images = model + "/images.bin";
  const std::string bytes = test::ReadFileToString(images);
  test::WriteStringToFile(images, bytes.substr(0, bytes.size() - 20));
  ExpectFailure("model_info --input_path " + model, images, "truncated");
  test::WriteStringToFile(images, bytes);
  // Unknown camera model id 42 in cameras.bin: count u64, camera_id u32, model i32.
  const std::string cameras = model + "/cameras.bin";
  std::string camera_bytes = test::ReadFileToString(cameras);
  camera_bytes[12] = 42;
  test::WriteStringToFile(cameras, camera_bytes);
  ExpectFailure("model_info --input_path " + model, cameras, "42");
  // No model at all.
  ExpectFailure("model_info --input_path " + dir.path(), dir.path(), "no COLMAP model");
}

TEST(MapperCli, UnknownCameraModelInDatabaseFails) {
  TempDir dir;
  const std::string db = MakeDatabase(dir);
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &raw), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(raw, "UPDATE cameras SET model = 42 WHERE camera_id = 2", nullptr,
                         nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(raw);
  ExpectFailure("database_info --database_path " + db, db, "unknown camera model id 42");
}

TEST(MapperCli, RelativeMotionsRefusesARigThatFitsNoImage) {
  TempDir dir;
  const std::string db = MakeDatabase(dir);
  const std::string rig = dir.File("rig.json");
  test::WriteStringToFile(rig, R"([{"cameras": [{"image_prefix": "cam0/", "ref_sensor": true},
                                                 {"image_prefix": "cam1/",
                                                  "cam_from_rig_translation": [-0.3, 0, 0]}]}])");
  ExpectFailure("relative_motions --database_path " + db + " --rig_config " + rig +
                    " --output_path " + dir.File("m.csv"),
                "cam0/", "left/000001.png");
  EXPECT_FALSE(std::filesystem::exists(dir.File("m.csv")));
  ExpectFailure("relative_motions --database_path " + dir.File("none.db") + " --rig_config " +
                    rig + " --output_path " + dir.File("m.csv"),
                dir.File("none.db"), "does not exist");
}

// --output_path naming one of the command's own inputs (the database, the
// rig, the motion table; also through another spelling of the path) fails
// before any work, and the input is left byte for byte as it was. Before,
// the CSV replaced the database and the command exited 0.
TEST(MapperCli, AnOutputPathThatIsAnInputIsRefusedAndTheInputKept) {
  TempDir dir;
  const std::string db = MakeDatabase(dir);
  const std::string rig = dir.File("rig.json");
  test::WriteStringToFile(rig, R"([{"cameras": [{"image_prefix": "left/", "ref_sensor": true},
                                                 {"image_prefix": "right/"}]}])");
  const std::string motions = dir.File("motions.csv");
  test::WriteStringToFile(
      motions, "station_i,station_j,view_type,num_correspondences,num_inliers,qw,qx,qy,qz,tx,ty,tz\n");
  const std::string db_bytes = test::ReadFileToString(db);
  const std::string rig_bytes = test::ReadFileToString(rig);
  const std::string motions_bytes = test::ReadFileToString(motions);
  const std::string db_other_spelling = dir.File(".") + "/./database.db";
  for (const std::string& target : {db, db_other_spelling, rig}) {
    ExpectFailure("relative_motions --database_path " + db + " --rig_config " + rig +
                      " --output_path " + target,
                  target, "is an input of this run");
  }
  for (const std::string& target : {db, rig, motions}) {
    ExpectFailure("filter_pairs --database_path " + db + " --rig_config " + rig +
                      " --lidar_path " + dir.File(".") + " --motions_path " + motions +
                      " --output_path " + target,
                  target, "is an input of this run");
  }
  EXPECT_EQ(test::ReadFileToString(db), db_bytes);
  EXPECT_EQ(test::ReadFileToString(rig), rig_bytes);
  EXPECT_EQ(test::ReadFileToString(motions), motions_bytes);
  EXPECT_FALSE(std::filesystem::exists(db + ".tmp"));
}

// Issue 14, class 6: an output that cannot be written (its folder would be
// inside a file) is found before any work: before the database is even
// opened, so a missing database is not what is reported. Before, both
// commands read the database and computed everything, then failed on writing.
TEST(MapperCli, AnUnwritableOutputIsRefusedBeforeAnyWork) {
  TempDir dir;
  const std::string rig = dir.File("rig.json");
  test::WriteStringToFile(rig, R"([{"cameras": [{"image_prefix": "left/", "ref_sensor": true},
                                                 {"image_prefix": "right/"}]}])");
  test::WriteStringToFile(dir.File("a_file"), "x");
  const std::string inside_a_file = dir.File("a_file") + "/out.csv";
  const std::string no_db = dir.File("none.db");
  ExpectFailure("relative_motions --database_path " + no_db + " --rig_config " + rig +
                    " --output_path " + inside_a_file,
                inside_a_file, "cannot write the relative-motion table");
  ExpectFailure("select_pairs --database_path " + no_db + " --rig_config " + rig +
                    " --lidar_path " + dir.File(".") + " --output_path " + inside_a_file,
                inside_a_file, "cannot write the match list");
  ExpectFailure("relative_motions --database_path " + no_db + " --rig_config " + rig +
                    " --output_path " + dir.File("."),
                dir.File("."), "(it is a folder)");
}

// Issue 14, class 1: an output path naming a file that is not the command's
// kind of output (the user's notes, say) is refused and the file kept; a
// table or match list an earlier run wrote is replaced as before. Before,
// any file there was replaced.
TEST(MapperCli, AFileNoRunWroteIsNotReplaced) {
  TempDir dir;
  const std::string rig = dir.File("rig.json");
  test::WriteStringToFile(rig, R"([{"cameras": [{"image_prefix": "left/", "ref_sensor": true},
                                                 {"image_prefix": "right/",
      "cam_from_rig_translation": [-0.4, 0, 0], "cam_from_rig_rotation": [1, 0, 0, 0]}]}])");
  const std::string notes = dir.File("notes.txt");
  test::WriteStringToFile(notes, "notes of the survey, day 2\n");
  const std::string no_db = dir.File("none.db");
  ExpectFailure("relative_motions --database_path " + no_db + " --rig_config " + rig +
                    " --output_path " + notes,
                notes, "exists and is not the relative-motion table that colmap-lidar wrote");
  ExpectFailure("select_pairs --database_path " + no_db + " --rig_config " + rig +
                    " --lidar_path " + dir.File(".") + " --output_path " + notes,
                notes, "is not a match list");
  ExpectFailure("filter_pairs --database_path " + no_db + " --rig_config " + rig +
                    " --lidar_path " + dir.File(".") + " --motions_path " + dir.File("m.csv") +
                    " --output_path " + notes,
                notes, "is not the validation table");
  EXPECT_EQ(test::ReadFileToString(notes), "notes of the survey, day 2\n");
  // An earlier run's table passes the check (and fails on the missing
  // database, as it should); so does an empty file.
  const std::string old_table = dir.File("old.csv");
  test::WriteStringToFile(old_table, "station_i,station_j,view_type,num_correspondences,"
                                     "num_inliers,qw,qx,qy,qz,tx,ty,tz\r\na,b,4view,1,1,1,0,0,0,0,0,0\n");
  test::WriteStringToFile(dir.File("empty.txt"), "");
  for (const std::string& out : {old_table, dir.File("empty.txt")}) {
    ExpectFailure("relative_motions --database_path " + no_db + " --rig_config " + rig +
                      " --output_path " + out,
                  no_db, "does not exist");
  }
  test::WriteStringToFile(dir.File("pairs.txt"), "left/1.png right/1.png\nleft/1.png left/2.png\n");
  ExpectFailure("select_pairs --database_path " + no_db + " --rig_config " + rig +
                    " --lidar_path " + dir.File(".") + " --output_path " + dir.File("pairs.txt"),
                rig, "no \"lidar\" object");  // the next check: the list passed
}

// Issue 14, class 7: a match whose image has no keypoints row (or fewer
// keypoints than the match's index) was a bare "vector::_M_range_check" out
// of a worker thread; now the database, the pair and the image are named.
TEST(MapperCli, AMatchToAMissingKeypointNamesThePairAndTheImage) {
  TempDir dir;
  const std::string path = dir.File("database.db");
  {
    Database db = Database::Create(path);
    const uint32_t camera =
        db.WriteCamera(Camera::FromFocalLength(CameraModelId::kPinhole, 500, 640, 480));
    for (const char* name : {"left/1.png", "right/1.png", "left/2.png", "right/2.png"}) {
      const uint32_t id = db.WriteImage({0, name, camera});
      if (id != 3) db.WriteKeypoints(id, std::vector<Keypoint>(100));
    }
    TwoViewGeometry g;
    g.config = static_cast<int>(TwoViewGeometryConfig::kCalibrated);
    g.inlier_matches = FeatureMatches(60);
    for (uint32_t i = 1; i <= 4; ++i) {
      for (uint32_t j = i + 1; j <= 4; ++j) db.WriteTwoViewGeometry(i, j, g);
    }
  }
  const std::string rig = dir.File("rig.json");
  test::WriteStringToFile(rig, R"([{"cameras": [{"image_prefix": "left/", "ref_sensor": true},
      {"image_prefix": "right/", "cam_from_rig_translation": [-0.4, 0, 0],
       "cam_from_rig_rotation": [1, 0, 0, 0]}]}])");
  ExpectFailure("relative_motions --database_path " + path + " --rig_config " + rig +
                    " --output_path " + dir.File("m.csv"),
                path, "refers to keypoint 0 of image_id 3, which has 0 (no keypoints row)");
  EXPECT_FALSE(std::filesystem::exists(dir.File("m.csv")));
}

TEST(MapperCli, ApplyRigWritesIntrinsicsAndRestoreDatabaseUndoesIt) {
  TempDir dir;
  const std::string db = MakeDatabase(dir);
  const std::string rig = dir.File("rig.json");
  test::WriteStringToFile(rig, R"([{"cameras": [
      {"image_prefix": "left/", "ref_sensor": true,
       "camera_model_name": "PINHOLE", "camera_params": [610, 611, 320, 240]},
      {"image_prefix": "right/", "cam_from_rig_translation": [-0.4, 0, 0]}]}])");
  const std::vector<Camera> before = Database::Open(db).ReadAllCameras();
  auto result = RunCommand(kMapper + " apply_rig --database_path " + db + " --rig_config " + rig);
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.out.find("2 cameras set"), std::string::npos) << result.out;
  for (const Camera& camera : Database::Open(db).ReadAllCameras()) {
    EXPECT_EQ(camera.model_id, CameraModelId::kPinhole);
    EXPECT_EQ(camera.params, (std::vector<double>{610, 611, 320, 240}));
  }
  // Nothing left to change the second time.
  result = RunCommand(kMapper + " apply_rig --database_path " + db + " --rig_config " + rig);
  EXPECT_NE(result.out.find(": 0 cameras set"), std::string::npos) << result.out;
  result = RunCommand(kMapper + " restore_database --database_path " + db);
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.out.find("2 cameras rows"), std::string::npos) << result.out;
  const std::vector<Camera> after = Database::Open(db).ReadAllCameras();
  ASSERT_EQ(after.size(), before.size());
  for (size_t i = 0; i < before.size(); ++i) {
    EXPECT_EQ(after[i].model_id, before[i].model_id);
    EXPECT_EQ(after[i].params, before[i].params);
  }
}

TEST(MapperCli, UsageErrorsExitWithStatusTwo) {
  auto result = RunCommand(kMapper + " database_info");
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_NE(result.err.find("--database_path"), std::string::npos) << result.err;
  result = RunCommand(kMapper + " no_such_command");
  EXPECT_EQ(result.exit_code, 2);
  result = RunCommand(kMapper);
  EXPECT_EQ(result.exit_code, 2);
  result = RunCommand(kMapper + " --help");
  EXPECT_EQ(result.exit_code, 0);
  EXPECT_NE(result.out.find("database_info"), std::string::npos);
}

TEST(MapperCli, RestoreUndoesAnUpdate) {
  TempDir dir;
  const std::string path = MakeDatabase(dir);
  {
    Database db = Database::Open(path, Database::Mode::kReadWrite);
    db.UpdateTwoViewGeometries({{ImagePairToPairId(1, 2), 1, {}}});
  }
  EXPECT_EQ(Database::Open(path).Summary().num_inlier_matches, 15u);
  const auto result = RunCommand(kMapper + " restore_two_view_geometries --database_path " + path);
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.out.find("restored 1"), std::string::npos) << result.out;
  const Database db = Database::Open(path);
  EXPECT_EQ(db.Summary().num_inlier_matches, 40u);
  EXPECT_EQ(db.ReadTwoViewGeometry(1, 2)->config, 2);
  EXPECT_FALSE(db.HasTable(Database::kTwoViewGeometriesBackupTable));
}

// select_pairs on a generated loop after COLMAP's feature extraction: the
// match list has each station's own two images and four image pairs per
// selected station pair, and COLMAP's matches_importer reads it: every
// station's stereo pair comes back verified, and nothing beyond the list is
// matched.
TEST(MapperCli, SelectPairsWritesAMatchListThatColmapImports) {
  const std::string colmap = test::ColmapExecutable();
  if (colmap.empty()) GTEST_SKIP() << "the colmap program is not installed; skipping";
  TempDir dir;
  const std::string dataset = dir.File("d"), db = dir.File("database.db");
  const int n = 8;
  ASSERT_EQ(RunCommand(std::string(COLMAP_LIDAR_TOOLS_DIR) + "/colmap_lidar_synth --output_path " +
                       dataset + " --num_stations " + std::to_string(n) +
                       " --trajectory loop --seed 2 --width 320 --height 240 --num_threads 2")
                .exit_code,
            0);
  ASSERT_EQ(RunCommand(test::kColmapEnv + colmap + " feature_extractor --database_path " + db +
                       " --image_path " + dataset + "/images --ImageReader.single_camera_per_folder 1"
                       " --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads 2")
                .exit_code,
            0);
  const std::string pairs = dir.File("pairs.txt");
  auto result = RunCommand(kMapper + " select_pairs --database_path " + db + " --lidar_path " +
                           dataset + "/lidar --rig_config " + dataset + "/rig.json --output_path " +
                           pairs + " --num_threads 2");
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.out.find("matches_importer --database_path " + db), std::string::npos);
  std::ifstream list(pairs);
  std::set<std::pair<std::string, std::string>> listed;
  size_t num_lines = 0;
  for (std::string a, b; list >> a >> b; ++num_lines) listed.insert({a, b});
  EXPECT_EQ(listed.size(), num_lines);
  EXPECT_GE(num_lines, static_cast<size_t>(n));
  EXPECT_EQ((num_lines - n) % 2, 0u);  // left-left and right-right per station pair
  for (int k = 0; k < n; ++k) {
    char name[16];
    std::snprintf(name, sizeof(name), "%06d", k);
    EXPECT_EQ(listed.count({"left/" + std::string(name) + ".png", "right/" + std::string(name) + ".png"}),
              1u) << name;
  }
  ASSERT_EQ(RunCommand(test::kColmapEnv + colmap + " matches_importer --database_path " + db +
                       " --match_list_path " + pairs +
                       " --match_type pairs --SiftMatching.use_gpu 0 --SiftMatching.num_threads 2")
                .exit_code,
            0);
  const Database database = Database::Open(db);
  std::map<uint32_t, std::string> names;
  for (const DatabaseImage& image : database.ReadAllImages()) names[image.image_id] = image.name;
  size_t num_stereo_verified = 0;
  for (const TwoViewGeometryRow& row : database.ReadAllTwoViewGeometries()) {
    const std::string a = names.at(row.image_id1), b = names.at(row.image_id2);
    EXPECT_TRUE(listed.count({a, b}) + listed.count({b, a}) == 1) << a << " " << b << " not listed";
    if (row.geometry.inlier_matches.size() >= 15 && a.substr(a.find('/')) == b.substr(b.find('/'))) {
      ++num_stereo_verified;
    }
  }
  EXPECT_EQ(num_stereo_verified, static_cast<size_t>(n));
}

}  // namespace
}  // namespace colmap_lidar
