// Drives the real `colmap` program (COLMAP 3.8 on Debian 12) against our
// readers and writers. Every test skips, saying so, where `colmap` is absent.
#include <sqlite3.h>

#include <filesystem>
#include <random>
#include <regex>

#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include "colmap_ext/database.h"
#include "base/rigid3.h"
#include "colmap_ext/sparse_model.h"
#include "tests/test_support.h"
#include "datasets/demo_images.h"

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;
using test::RunCommand;
using test::TempDir;

// First integer column of every row SQLite returns for `sql`.
std::vector<int64_t> SqliteColumn(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* stmt = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt, nullptr), SQLITE_OK)
      << sqlite3_errmsg(db);
  std::vector<int64_t> values;
  while (sqlite3_step(stmt) == SQLITE_ROW) values.push_back(sqlite3_column_int64(stmt, 0));
  sqlite3_finalize(stmt);
  sqlite3_close(db);
  return values;
}

int64_t SqliteValue(const std::string& path, const std::string& sql) {
  const auto column = SqliteColumn(path, sql);
  return column.empty() ? -1 : column[0];
}

// Runs `colmap ARGS` headless; fails the test (with COLMAP's output) if it
// does not exit 0.
test::CommandResult Colmap(const std::string& args) {
  const std::string command =
      std::string(test::kColmapEnv) + test::ColmapExecutable() + " " + args;
  test::CommandResult result = RunCommand(command);
  EXPECT_EQ(result.exit_code, 0) << command << "\n" << result.out << result.err;
  return result;
}

// The number after "<label>: " in COLMAP's model_analyzer output.
long AnalyzerCount(const std::string& text, const std::string& label) {
  std::smatch match;
  if (!std::regex_search(text, match, std::regex(label + ":\\s*(\\d+)"))) return -1;
  return std::stol(match[1]);
}

void ExpectSameModel(const SparseModel& a, const SparseModel& b) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (const auto& [id, cam] : a.cameras) {
    const Camera& other = b.cameras.at(id);
    EXPECT_EQ(cam.model_id, other.model_id);
    EXPECT_EQ(cam.width, other.width);
    EXPECT_EQ(cam.height, other.height);
    EXPECT_EQ(cam.params, other.params) << "camera " << id;
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (const auto& [id, image] : a.images) {
    const Image& other = b.images.at(id);
    EXPECT_EQ(image.name, other.name);
    EXPECT_EQ(image.camera_id, other.camera_id);
    EXPECT_EQ(image.cam_from_world.ToParams(), other.cam_from_world.ToParams()) << image.name;
    ASSERT_EQ(image.points2D.size(), other.points2D.size()) << image.name;
    for (size_t k = 0; k < image.points2D.size(); ++k) {
      EXPECT_EQ(image.points2D[k].xy, other.points2D[k].xy);
      EXPECT_EQ(image.points2D[k].point3D_id, other.points2D[k].point3D_id);
    }
  }
  ASSERT_EQ(a.points3D.size(), b.points3D.size());
  for (const auto& [id, point] : a.points3D) {
    const Point3D& other = b.points3D.at(id);
    EXPECT_EQ(point.xyz, other.xyz) << "point " << id;
    EXPECT_EQ(point.color, other.color);
    EXPECT_EQ(point.error, other.error);
    ASSERT_EQ(point.track.size(), other.track.size());
    for (size_t k = 0; k < point.track.size(); ++k) {
      EXPECT_EQ(point.track[k].image_id, other.track[k].image_id);
      EXPECT_EQ(point.track[k].point2D_idx, other.track[k].point2D_idx);
    }
  }
}

// Images of a textured corner seen from 4 stereo stations, passed through
// COLMAP's feature extraction and exhaustive matching once for all tests.
class ColmapInterop : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (test::ColmapExecutable().empty()) return;
    dir_ = new TempDir("colmap_interop");
    DemoImagesOptions options;
    options.num_stations = 4;
    options.seed = 11;
    demo_ = new DemoImages(WriteDemoImages(options, dir_->File("images")));
    const auto& p = demo_->camera.params;
    const std::string params = std::to_string(p[0]) + "," + std::to_string(p[1]) + "," +
                               std::to_string(p[2]) + "," + std::to_string(p[3]);
    Colmap("feature_extractor --database_path " + DatabasePath() + " --image_path " +
           dir_->File("images") +
           " --ImageReader.single_camera_per_folder 1 --ImageReader.camera_model PINHOLE"
           " --ImageReader.camera_params " + params +
           " --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads 2");
    Colmap("exhaustive_matcher --database_path " + DatabasePath() +
           " --SiftMatching.use_gpu 0 --SiftMatching.num_threads 2");
  }
  static void TearDownTestSuite() {
    delete demo_;
    delete dir_;
    demo_ = nullptr;
    dir_ = nullptr;
  }
  void SetUp() override {
    if (dir_ == nullptr) GTEST_SKIP() << "the colmap program is not installed; skipping";
  }
  static std::string DatabasePath() { return dir_->File("database.db"); }

  // Runs `colmap mapper` on a database; returns the folder of model 0.
  static std::string RunMapper(const std::string& database_path, const std::string& out) {
    fs::create_directories(out);
    Colmap("mapper --database_path " + database_path + " --image_path " +
           dir_->File("images") + " --output_path " + out +
           " --Mapper.ba_refine_focal_length 0 --Mapper.ba_refine_principal_point 0"
           " --Mapper.ba_refine_extra_params 0 --Mapper.num_threads 2");
    return out + "/0";
  }

  static TempDir* dir_;
  static DemoImages* demo_;
};
TempDir* ColmapInterop::dir_ = nullptr;
DemoImages* ColmapInterop::demo_ = nullptr;

TEST_F(ColmapInterop, ExtractedAndMatchedCountsEqualSqlite) {
  const std::string path = DatabasePath();
  const Database db = Database::Open(path);
  const std::vector<DatabaseImage> images = db.ReadAllImages();
  ASSERT_EQ(images.size(), 8u);
  // single_camera_per_folder: left/ and right/ get their own camera.
  EXPECT_EQ(db.ReadAllCameras().size(), 2u);
  for (const DatabaseImage& image : images) {
    const size_t ours = db.ReadKeypoints(image.image_id).size();
    EXPECT_EQ(static_cast<int64_t>(ours),
              SqliteValue(path, "SELECT rows FROM keypoints WHERE image_id = " +
                                    std::to_string(image.image_id)))
        << image.name;
    EXPECT_GT(ours, 300u) << image.name << ": too few SIFT features on the texture";
  }
  size_t inliers = 0, verified = 0;
  for (const TwoViewGeometryRow& row : db.ReadAllTwoViewGeometries()) {
    EXPECT_EQ(static_cast<int64_t>(row.geometry.inlier_matches.size()),
              SqliteValue(path, "SELECT rows FROM two_view_geometries WHERE pair_id = " +
                                    std::to_string(row.pair_id)));
    EXPECT_EQ(ImagePairToPairId(row.image_id1, row.image_id2), row.pair_id);
    EXPECT_LT(row.image_id1, row.image_id2);
    inliers += row.geometry.inlier_matches.size();
    verified += row.geometry.inlier_matches.empty() ? 0 : 1;
  }
  for (const MatchesRow& row : db.ReadAllMatches()) {
    EXPECT_EQ(static_cast<int64_t>(db.ReadMatches(row.image_id1, row.image_id2).size()),
              SqliteValue(path, "SELECT rows FROM matches WHERE pair_id = " +
                                    std::to_string(row.pair_id)));
  }
  EXPECT_EQ(static_cast<int64_t>(inliers),
            SqliteValue(path, "SELECT SUM(rows) FROM two_view_geometries"));
  EXPECT_EQ(static_cast<int64_t>(verified),
            SqliteValue(path, "SELECT COUNT(*) FROM two_view_geometries WHERE rows > 0"));
  // Neighbouring stations overlap: most of the 28 pairs verify.
  EXPECT_GE(verified, 20u);
  // Every stereo pair verifies with many inliers.
  std::map<std::string, const DatabaseImage*> by_name;
  for (const DatabaseImage& image : images) by_name[image.name] = &image;
  for (const std::string station : {"000000", "000001", "000002", "000003"}) {
    ASSERT_EQ(by_name.count("left/" + station + ".png"), 1u);
    ASSERT_EQ(by_name.count("right/" + station + ".png"), 1u);
    const auto stereo = db.ReadTwoViewGeometry(by_name["left/" + station + ".png"]->image_id,
                                               by_name["right/" + station + ".png"]->image_id);
    ASSERT_TRUE(stereo.has_value()) << station;
    EXPECT_GT(stereo->inlier_matches.size(), 100u) << station;
  }
  // F as we read it (row-major) and the inlier columns as we read them (image
  // 1 first) satisfy the epipolar constraint: every pair's median Sampson
  // distance is inside COLMAP's 4 px threshold and the typical pair's well
  // below 1 px. A transposed F or swapped columns would give tens of pixels.
  int num_checked = 0;
  std::vector<double> pair_medians;
  for (const TwoViewGeometryRow& row : db.ReadAllTwoViewGeometries()) {
    if (!row.geometry.F || row.geometry.inlier_matches.empty() ||
        row.geometry.config != static_cast<int>(TwoViewGeometryConfig::kCalibrated)) {
      continue;
    }
    const std::vector<Keypoint> k1 = db.ReadKeypoints(row.image_id1);
    const std::vector<Keypoint> k2 = db.ReadKeypoints(row.image_id2);
    const Eigen::Matrix3d& f = *row.geometry.F;
    std::vector<double> sampson;
    for (const FeatureMatch& m : row.geometry.inlier_matches) {
      const Eigen::Vector3d x1(k1.at(m.point2D_idx1).x, k1.at(m.point2D_idx1).y, 1);
      const Eigen::Vector3d x2(k2.at(m.point2D_idx2).x, k2.at(m.point2D_idx2).y, 1);
      const Eigen::Vector3d fx1 = f * x1, ftx2 = f.transpose() * x2;
      const double c = x2.dot(fx1);
      sampson.push_back(c * c / (fx1.head<2>().squaredNorm() + ftx2.head<2>().squaredNorm()));
    }
    std::nth_element(sampson.begin(), sampson.begin() + sampson.size() / 2, sampson.end());
    const double median = std::sqrt(sampson[sampson.size() / 2]);
    EXPECT_LT(median, /*colmap_max_error_px=*/4.0)
        << "pair " << row.image_id1 << "-" << row.image_id2;
    pair_medians.push_back(median);
    ++num_checked;
  }
  ASSERT_FALSE(pair_medians.empty());
  std::nth_element(pair_medians.begin(), pair_medians.begin() + pair_medians.size() / 2,
                   pair_medians.end());
  EXPECT_LT(pair_medians[pair_medians.size() / 2], /*max_typical_sampson_px=*/1.0);
  EXPECT_GE(num_checked, 20);
}

TEST_F(ColmapInterop, DatabaseInfoAgreesWithSqlite) {
  const std::string path = DatabasePath();
  const auto result = RunCommand(std::string(COLMAP_LIDAR_MAPPER_EXE) +
                                 " database_info --database_path " + path);
  ASSERT_EQ(result.exit_code, 0) << result.err;
  const nlohmann::json info = nlohmann::json::parse(result.out);
  EXPECT_EQ(info["num_cameras"], SqliteValue(path, "SELECT COUNT(*) FROM cameras"));
  EXPECT_EQ(info["num_images"], SqliteValue(path, "SELECT COUNT(*) FROM images"));
  EXPECT_EQ(info["num_keypoints"], SqliteValue(path, "SELECT SUM(rows) FROM keypoints"));
  EXPECT_EQ(info["num_matched_pairs"],
            SqliteValue(path, "SELECT COUNT(*) FROM matches WHERE rows > 0"));
  EXPECT_EQ(info["num_verified_pairs"],
            SqliteValue(path, "SELECT COUNT(*) FROM two_view_geometries WHERE rows > 0"));
  EXPECT_EQ(info["num_inlier_matches"],
            SqliteValue(path, "SELECT SUM(rows) FROM two_view_geometries"));
  const auto configs = SqliteColumn(
      path, "SELECT config FROM two_view_geometries WHERE rows > 0 ORDER BY config");
  std::map<std::string, int64_t> expected;
  for (int64_t config : configs) ++expected[TwoViewGeometryConfigName(static_cast<int>(config))];
  using ConfigCounts = std::map<std::string, int64_t>;
  EXPECT_EQ(info["verified_pairs_by_config"].get<ConfigCounts>(), expected);
}

// A model with the demo's true poses, two camera models and random points
// projected into every image that sees them.
SparseModel MakeModel(const DemoImages& demo, uint32_t seed) {
  SparseModel model = DemoGroundTruthModel(demo);
  Camera& right = model.cameras.at(2);
  right.model_id = CameraModelId::kOpenCV;
  right.params = {520.5, 519.25, 321.125, 239.75, -0.05, 0.01, 0.001, -0.0005};
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> x(-2, 2), y(-1.5, 1.5), z(-0.5, 0.5);
  uint64_t point_id = 1;
  for (int p = 0; p < 400; ++p) {
    const Eigen::Vector3d xyz(x(rng), y(rng), z(rng));
    Point3D point;
    point.xyz = xyz;
    point.color << static_cast<uint8_t>(p % 256), 7, 200;
    point.error = 0.25 + 0.001 * p;
    for (auto& [id, image] : model.images) {
      const Eigen::Vector3d in_cam = image.cam_from_world * xyz;
      if (in_cam.z() < 0.1) continue;
      const Eigen::Vector2d uv =
          model.cameras.at(image.camera_id).ImgFromCam(in_cam.hnormalized());
      if (uv.x() < 0 || uv.y() < 0 || uv.x() > 640 || uv.y() > 480) continue;
      point.track.push_back({id, static_cast<uint32_t>(image.points2D.size())});
      image.points2D.push_back({uv, point_id});
    }
    if (point.track.size() < 2) {  // keep the observation as a plain 2D point
      for (const TrackElement& el : point.track) {
        model.images.at(el.image_id).points2D[el.point2D_idx].point3D_id = kInvalidPoint3DId;
      }
      continue;
    }
    model.points3D[point_id++] = point;
  }
  return model;
}

TEST_F(ColmapInterop, OurModelOpensInColmapAndConvertsLosslessly) {
  TempDir work("model_roundtrip");
  const SparseModel model = MakeModel(*demo_, 5);
  ASSERT_GT(model.points3D.size(), 100u);
  model.CheckConsistency();
  WriteSparseModel(model, work.File("ours"), ModelFormat::kBinary);

  const auto analyzed = Colmap("model_analyzer --path " + work.File("ours"));
  const std::string text = analyzed.out + analyzed.err;
  EXPECT_EQ(AnalyzerCount(text, "Cameras"), 2) << text;
  EXPECT_EQ(AnalyzerCount(text, "Images"), static_cast<long>(model.images.size())) << text;
  EXPECT_EQ(AnalyzerCount(text, "Registered images"), static_cast<long>(model.images.size()));
  EXPECT_EQ(AnalyzerCount(text, "Points"), static_cast<long>(model.points3D.size())) << text;
  EXPECT_EQ(AnalyzerCount(text, "Observations"), static_cast<long>(model.NumObservations()))
      << text;

  // bin -> txt by COLMAP: our text reader gets the same values.
  fs::create_directories(work.File("txt"));
  Colmap("model_converter --input_path " + work.File("ours") + " --output_path " +
         work.File("txt") + " --output_type TXT");
  ASSERT_TRUE(fs::exists(work.File("txt/images.txt")));
  ExpectSameModel(ReadSparseModelText(work.File("txt")), model);
  // txt -> bin by COLMAP: identical values again.
  fs::create_directories(work.File("bin"));
  Colmap("model_converter --input_path " + work.File("txt") + " --output_path " +
         work.File("bin") + " --output_type BIN");
  ExpectSameModel(ReadSparseModelBinary(work.File("bin")), model);

  // Our text model is read by COLMAP too.
  WriteSparseModel(model, work.File("ours_txt"), ModelFormat::kText);
  const auto analyzed_txt = Colmap("model_analyzer --path " + work.File("ours_txt"));
  EXPECT_EQ(AnalyzerCount(analyzed_txt.out + analyzed_txt.err, "Observations"),
            static_cast<long>(model.NumObservations()));
}

TEST_F(ColmapInterop, ColmapMapperModelIsReadWithoutLoss) {
  TempDir work("mapper_model");
  const std::string db = work.File("database.db");
  fs::copy_file(DatabasePath(), db);
  const std::string model_path = RunMapper(db, work.File("sparse"));
  ASSERT_TRUE(fs::exists(model_path + "/images.bin"));

  const SparseModel colmap_model = ReadSparseModel(model_path);
  colmap_model.CheckConsistency();
  const auto analyzed = Colmap("model_analyzer --path " + model_path);
  const std::string text = analyzed.out + analyzed.err;
  EXPECT_EQ(AnalyzerCount(text, "Cameras"), static_cast<long>(colmap_model.cameras.size()));
  EXPECT_EQ(AnalyzerCount(text, "Images"), static_cast<long>(colmap_model.images.size()));
  EXPECT_EQ(AnalyzerCount(text, "Points"), static_cast<long>(colmap_model.points3D.size()));
  EXPECT_EQ(AnalyzerCount(text, "Observations"),
            static_cast<long>(colmap_model.NumObservations()));
  EXPECT_EQ(colmap_model.images.size(), 8u) << "colmap mapper did not register every image";

  // Our binary reader and COLMAP's own text export agree on every value.
  fs::create_directories(work.File("txt"));
  Colmap("model_converter --input_path " + model_path + " --output_path " +
         work.File("txt") + " --output_type TXT");
  ExpectSameModel(ReadSparseModelText(work.File("txt")), colmap_model);
  // Written back by us, read by us: nothing lost.
  WriteSparseModel(colmap_model, work.File("rewritten"), ModelFormat::kBinary);
  ExpectSameModel(ReadSparseModelBinary(work.File("rewritten")), colmap_model);
  // And the same sizes as COLMAP's files (same records, same layout).
  for (const char* file : {"cameras.bin", "images.bin", "points3D.bin"}) {
    EXPECT_EQ(fs::file_size(work.File("rewritten/") + file),
              fs::file_size(model_path + "/" + file)) << file;
  }
}

TEST_F(ColmapInterop, MapperAcceptsUpdatedDatabaseAndRestoreRecoversRows) {
  TempDir work("updated_db");
  const std::string db_path = work.File("database.db");
  fs::copy_file(DatabasePath(), db_path);
  const std::vector<TwoViewGeometryRow> original =
      Database::Open(DatabasePath()).ReadAllTwoViewGeometries();

  // Mark every pair between station 0 and station 3 DEGENERATE, as the LiDAR
  // check will for a rejected station pair.
  std::vector<uint32_t> station0, station3;
  {
    Database db = Database::Open(db_path, Database::Mode::kReadWrite);
    for (const DatabaseImage& image : db.ReadAllImages()) {
      if (image.name.find("000000") != std::string::npos) station0.push_back(image.image_id);
      if (image.name.find("000003") != std::string::npos) station3.push_back(image.image_id);
    }
    std::vector<Database::TwoViewGeometryUpdate> updates;
    for (uint32_t a : station0) {
      for (uint32_t b : station3) {
        if (db.ReadTwoViewGeometry(a, b)) {
          updates.push_back({ImagePairToPairId(a, b),
                             static_cast<int>(TwoViewGeometryConfig::kDegenerate), {}});
        }
      }
    }
    ASSERT_FALSE(updates.empty());
    db.UpdateTwoViewGeometries(updates);
    EXPECT_EQ(db.NumBackedUpTwoViewGeometries(), updates.size());
  }

  const std::string model_path = RunMapper(db_path, work.File("sparse"));
  const SparseModel model = ReadSparseModel(model_path);
  EXPECT_EQ(model.images.size(), 8u);
  const auto restore = RunCommand(std::string(COLMAP_LIDAR_MAPPER_EXE) +
                                  " restore_two_view_geometries --database_path " + db_path);
  ASSERT_EQ(restore.exit_code, 0) << restore.err;
  const Database restored_db = Database::Open(db_path);
  const std::vector<TwoViewGeometryRow> restored = restored_db.ReadAllTwoViewGeometries();
  ASSERT_EQ(restored.size(), original.size());
  for (size_t i = 0; i < original.size(); ++i) {
    EXPECT_EQ(restored[i].pair_id, original[i].pair_id);
    EXPECT_EQ(restored[i].geometry.config, original[i].geometry.config);
    EXPECT_EQ(restored[i].geometry.inlier_matches, original[i].geometry.inlier_matches);
    EXPECT_EQ(restored[i].geometry.F.has_value(), original[i].geometry.F.has_value());
    if (original[i].geometry.F) {
      EXPECT_EQ(*restored[i].geometry.F, *original[i].geometry.F);
    }
  }
  EXPECT_FALSE(restored_db.HasTable(Database::kTwoViewGeometriesBackupTable));
}

// Our ImgFromCam agrees with COLMAP's camera models: keypoints projected by
// us with strong distortion are triangulated by `colmap point_triangulator`
// (which undistorts with COLMAP's own code) back onto the true points.
TEST_F(ColmapInterop, CameraModelsAgreeWithColmapTriangulation) {
  TempDir work("camera_models");
  const std::vector<std::pair<CameraModelId, std::vector<double>>> cameras = {
      {CameraModelId::kSimplePinhole, {480, 320, 240}},
      {CameraModelId::kPinhole, {480, 470, 318, 245}},
      {CameraModelId::kSimpleRadial, {480, 320, 240, -0.08}},
      {CameraModelId::kRadial, {480, 322, 238, -0.1, 0.02}},
      {CameraModelId::kOpenCV, {480, 470, 318, 245, -0.15, 0.03, 0.002, -0.001}},
      {CameraModelId::kOpenCVFisheye, {400, 405, 320, 240, 0.05, -0.01, 0.002, -0.0005}},
      {CameraModelId::kFullOpenCV,
       {480, 470, 318, 245, -0.12, 0.02, 0.001, -0.002, 0.001, 0.01, -0.005, 0.002}},
  };
  SparseModel input;
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-1, 1);
  for (size_t c = 0; c < cameras.size(); ++c) {
    Camera camera = Camera::FromFocalLength(cameras[c].first, 480, 640, 480);
    camera.camera_id = static_cast<uint32_t>(c + 1);
    camera.params = cameras[c].second;
    input.cameras[camera.camera_id] = camera;
    Image image;
    image.image_id = camera.camera_id;
    image.camera_id = camera.camera_id;
    image.name = "cam" + std::to_string(c) + ".png";
    // Cameras on an arc 4 m from the points, looking at the origin.
    const double angle = -0.45 + 0.15 * static_cast<double>(c);
    const Eigen::Vector3d center(4 * std::sin(angle), 0.2 * u(rng), -4 * std::cos(angle));
    const Eigen::Quaterniond world_from_cam(Eigen::AngleAxisd(-angle, Eigen::Vector3d::UnitY()));
    image.cam_from_world = Rigid3d(world_from_cam, center).Inverse();
    input.images[image.image_id] = image;
  }
  // Each true point, and which keypoint of each image sees it.
  std::vector<Eigen::Vector3d> truth;
  std::map<std::pair<uint32_t, uint32_t>, size_t> truth_of_keypoint;
  for (int p = 0; p < 300; ++p) {
    const Eigen::Vector3d xyz(1.5 * u(rng), 1.0 * u(rng), 0.8 * u(rng));
    for (auto& [id, image] : input.images) {
      const Eigen::Vector2d uv =
          input.cameras.at(image.camera_id).ImgFromCam((image.cam_from_world * xyz).hnormalized());
      if (!(uv.x() > 1 && uv.y() > 1 && uv.x() < 639 && uv.y() < 479)) continue;
      truth_of_keypoint[{id, static_cast<uint32_t>(image.points2D.size())}] = truth.size();
      image.points2D.push_back({uv, kInvalidPoint3DId});
    }
    truth.push_back(xyz);
  }
  // The database COLMAP triangulates from: same cameras, images, keypoints,
  // and every true correspondence as a CALIBRATED inlier match.
  const std::string db_path = work.File("database.db");
  {
    Database db = Database::Create(db_path);
    for (const auto& [id, camera] : input.cameras) db.WriteCamera(camera);
    for (const auto& [id, image] : input.images) {
      db.WriteImage({id, image.name, image.camera_id});
      std::vector<Keypoint> keypoints;
      for (const Point2D& p : image.points2D) {
        keypoints.push_back({static_cast<float>(p.xy.x()), static_cast<float>(p.xy.y())});
      }
      db.WriteKeypoints(id, keypoints);
    }
    for (const auto& [id1, image1] : input.images) {
      for (const auto& [id2, image2] : input.images) {
        if (id2 <= id1) continue;
        TwoViewGeometry geometry;
        geometry.config = static_cast<int>(TwoViewGeometryConfig::kCalibrated);
        for (uint32_t k1 = 0; k1 < image1.points2D.size(); ++k1) {
          for (uint32_t k2 = 0; k2 < image2.points2D.size(); ++k2) {
            if (truth_of_keypoint.at({id1, k1}) == truth_of_keypoint.at({id2, k2})) {
              geometry.inlier_matches.push_back({k1, k2});
            }
          }
        }
        db.WriteMatches(id1, id2, geometry.inlier_matches);
        db.WriteTwoViewGeometry(id1, id2, geometry);
      }
    }
  }
  // COLMAP reads the keypoints as float32: the model gets the same values.
  for (auto& [id, image] : input.images) {
    for (Point2D& p : image.points2D) p.xy = p.xy.cast<float>().cast<double>();
  }
  WriteSparseModel(input, work.File("input"), ModelFormat::kText);
  fs::create_directories(work.File("output"));
  fs::create_directories(work.File("no_images"));
  Colmap("point_triangulator --database_path " + db_path + " --image_path " +
         work.File("no_images") + " --input_path " + work.File("input") +
         " --output_path " + work.File("output") +
         " --Mapper.ba_refine_focal_length 0 --Mapper.ba_refine_principal_point 0"
         " --Mapper.ba_refine_extra_params 0");
  const SparseModel output = ReadSparseModel(work.File("output"));
  ASSERT_GT(output.points3D.size(), 250u);
  double max_error_m = 0, max_reproj_px = 0;
  for (const auto& [id, point] : output.points3D) {
    const size_t t = truth_of_keypoint.at({point.track[0].image_id, point.track[0].point2D_idx});
    for (const TrackElement& el : point.track) {
      EXPECT_EQ(truth_of_keypoint.at({el.image_id, el.point2D_idx}), t);
    }
    max_error_m = std::max(max_error_m, (point.xyz - truth[t]).norm());
    max_reproj_px = std::max(max_reproj_px, point.error);
  }
  // float32 keypoints (about 3e-5 px here) bound what agreement can show.
  EXPECT_LT(max_error_m, /*max_triangulation_error_m=*/1e-4);
  EXPECT_LT(max_reproj_px, /*max_reprojection_error_px=*/1e-3);
}

}  // namespace
}  // namespace colmap_lidar
