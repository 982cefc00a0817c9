#include "colmap_ext/database.h"
#include "base/rigid3.h"

#include <sqlite3.h>
#include <unistd.h>

#include <filesystem>
#include <random>

#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

using test::TempDir;

// Runs SQL on a database file directly through SQLite, returning the first
// column of the first row as an integer (0 when there is no row).
int64_t RawQuery(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  sqlite3_stmt* stmt = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt, nullptr), SQLITE_OK)
      << sqlite3_errmsg(db);
  int64_t value = 0;
  if (sqlite3_step(stmt) == SQLITE_ROW) value = sqlite3_column_int64(stmt, 0);
  sqlite3_finalize(stmt);
  sqlite3_close(db);
  return value;
}

void RawExec(const std::string& path, const std::string& sql) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  char* error = nullptr;
  ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &error), SQLITE_OK)
      << (error ? error : "");
  sqlite3_close(db);
}

FeatureMatches RandomMatches(std::mt19937& rng, size_t n, uint32_t max_idx) {
  std::uniform_int_distribution<uint32_t> idx(0, max_idx - 1);
  FeatureMatches matches(n);
  for (FeatureMatch& m : matches) m = {idx(rng), idx(rng)};
  return matches;
}

TwoViewGeometry RandomGeometry(std::mt19937& rng, size_t n) {
  std::normal_distribution<double> g(0, 1);
  TwoViewGeometry geometry;
  geometry.config = static_cast<int>(TwoViewGeometryConfig::kCalibrated);
  geometry.inlier_matches = RandomMatches(rng, n, 50);
  Eigen::Matrix3d f;
  for (int i = 0; i < 9; ++i) f(i / 3, i % 3) = g(rng);
  geometry.F = f;
  geometry.E = f.transpose();
  geometry.H = f + 3 * Eigen::Matrix3d::Identity();
  geometry.cam2_from_cam1_rotation =
      Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
  geometry.cam2_from_cam1_translation = Eigen::Vector3d(g(rng), g(rng), g(rng));
  return geometry;
}

// A database with 3 cameras, 4 images, keypoints, matches of every pair and
// two-view geometries of 4 pairs.
void FillSampleDatabase(Database* db, std::mt19937& rng) {
  Camera cam = Camera::FromFocalLength(CameraModelId::kPinhole, 500, 640, 480);
  EXPECT_EQ(db->WriteCamera(cam), 1u);
  cam.model_id = CameraModelId::kOpenCV;
  cam.params = {500, 505, 320, 240, -0.1, 0.01, 0.001, -0.002};
  EXPECT_EQ(db->WriteCamera(cam), 2u);
  Camera simple = Camera::FromFocalLength(CameraModelId::kSimpleRadial, 400, 800, 600);
  simple.camera_id = 7;
  EXPECT_EQ(db->WriteCamera(simple), 7u);
  std::uniform_real_distribution<float> coord(0, 640);
  for (uint32_t i = 1; i <= 4; ++i) {
    EXPECT_EQ(db->WriteImage({0, "img" + std::to_string(i) + ".png", i <= 2 ? 1u : 2u}), i);
    std::vector<Keypoint> keypoints(40 + 10 * i);
    for (Keypoint& k : keypoints) k = {coord(rng), coord(rng)};
    db->WriteKeypoints(i, keypoints);
  }
  for (uint32_t i = 1; i <= 4; ++i) {
    for (uint32_t j = i + 1; j <= 4; ++j) {
      db->WriteMatches(i, j, RandomMatches(rng, 10 * i + j, 40));
    }
  }
  db->WriteTwoViewGeometry(1, 2, RandomGeometry(rng, 12));
  db->WriteTwoViewGeometry(1, 3, RandomGeometry(rng, 8));
  db->WriteTwoViewGeometry(3, 2, RandomGeometry(rng, 5));  // stored as (2, 3)
  TwoViewGeometry failed;
  failed.config = static_cast<int>(TwoViewGeometryConfig::kUndefined);
  db->WriteTwoViewGeometry(2, 4, failed);
}

void ExpectSameGeometry(const TwoViewGeometry& a, const TwoViewGeometry& b) {
  EXPECT_EQ(a.config, b.config);
  EXPECT_EQ(a.inlier_matches, b.inlier_matches);
  ASSERT_EQ(a.F.has_value(), b.F.has_value());
  if (a.F) {
    EXPECT_EQ(*a.F, *b.F);
    EXPECT_EQ(*a.E, *b.E);
    EXPECT_EQ(*a.H, *b.H);
  }
  ASSERT_EQ(a.cam2_from_cam1_rotation.has_value(), b.cam2_from_cam1_rotation.has_value());
  if (a.cam2_from_cam1_rotation) {
    EXPECT_EQ(a.cam2_from_cam1_rotation->coeffs(), b.cam2_from_cam1_rotation->coeffs());
    EXPECT_EQ(*a.cam2_from_cam1_translation, *b.cam2_from_cam1_translation);
  }
}

TEST(Database, PairIdFollowsColmap) {
  EXPECT_EQ(ImagePairToPairId(1, 2), 2147483647ull * 1 + 2);
  EXPECT_EQ(ImagePairToPairId(2, 1), ImagePairToPairId(1, 2));
  EXPECT_EQ(ImagePairToPairId(5, 3), 2147483647ull * 3 + 5);
  const auto [a, b] = PairIdToImagePair(ImagePairToPairId(2147483646, 17));
  EXPECT_EQ(a, 17u);
  EXPECT_EQ(b, 2147483646u);
}

TEST(Database, WrittenRowsReadBackInEitherOrder) {
  TempDir dir;
  std::mt19937 rng(3);
  const std::string path = dir.File("db.db");
  {
    Database db = Database::Create(path);
    FillSampleDatabase(&db, rng);
  }
  const Database db = Database::Open(path);
  EXPECT_EQ(db.UserVersion(), 3800);
  const std::vector<Camera> cameras = db.ReadAllCameras();
  ASSERT_EQ(cameras.size(), 3u);
  EXPECT_EQ(cameras[1].model_id, CameraModelId::kOpenCV);
  EXPECT_EQ(cameras[1].params[7], -0.002);
  EXPECT_EQ(cameras[2].camera_id, 7u);
  const std::vector<DatabaseImage> images = db.ReadAllImages();
  ASSERT_EQ(images.size(), 4u);
  EXPECT_EQ(images[2].name, "img3.png");
  EXPECT_EQ(images[2].camera_id, 2u);
  EXPECT_EQ(db.ReadKeypoints(3).size(), 70u);
  EXPECT_TRUE(db.ReadKeypoints(99).empty());

  const FeatureMatches m13 = db.ReadMatches(1, 3);
  const FeatureMatches m31 = db.ReadMatches(3, 1);
  ASSERT_EQ(m13.size(), 13u);
  for (size_t k = 0; k < m13.size(); ++k) {
    EXPECT_EQ(m13[k].point2D_idx1, m31[k].point2D_idx2);
    EXPECT_EQ(m13[k].point2D_idx2, m31[k].point2D_idx1);
  }

  // Written as (3, 2): stored with image 2 first, read back either way.
  const auto g23 = db.ReadTwoViewGeometry(2, 3);
  const auto g32 = db.ReadTwoViewGeometry(3, 2);
  ASSERT_TRUE(g23 && g32);
  ASSERT_EQ(g23->inlier_matches.size(), 5u);
  EXPECT_EQ(g23->inlier_matches[0].point2D_idx1, g32->inlier_matches[0].point2D_idx2);
  EXPECT_LT((*g23->F - g32->F->transpose()).norm(), 1e-15);
  const Rigid3d cam3_from_cam2(*g23->cam2_from_cam1_rotation, *g23->cam2_from_cam1_translation);
  const Rigid3d cam2_from_cam3(*g32->cam2_from_cam1_rotation, *g32->cam2_from_cam1_translation);
  const Rigid3d identity = cam2_from_cam3 * cam3_from_cam2;
  EXPECT_LT(identity.translation.norm(), 1e-12);
  EXPECT_FALSE(db.ReadTwoViewGeometry(1, 4).has_value());
  EXPECT_EQ(db.ReadAllTwoViewGeometries().size(), 4u);
  EXPECT_EQ(db.ReadAllMatches().size(), 6u);
}

TEST(Database, DescriptorsReadBackAsWritten) {
  TempDir dir;
  const std::string path = dir.File("db.db");
  std::vector<std::array<uint8_t, 128>> written(5);
  for (size_t r = 0; r < written.size(); ++r) {
    for (size_t c = 0; c < 128; ++c) written[r][c] = static_cast<uint8_t>((r * 131 + c * 7) % 256);
  }
  {
    Database db = Database::Create(path);
    Camera camera = Camera::FromFocalLength(CameraModelId::kPinhole, 500, 640, 480);
    const uint32_t camera_id = db.WriteCamera(camera);
    const uint32_t a = db.WriteImage({0, "a.png", camera_id});
    db.WriteImage({0, "b.png", camera_id});
    db.WriteDescriptors(a, written);
  }
  const Database db = Database::Open(path);
  const Database::Descriptors read = db.ReadDescriptors(1);
  ASSERT_EQ(read.rows, 5u);
  ASSERT_EQ(read.cols, 128u);
  for (size_t r = 0; r < 5; ++r) {
    for (size_t c = 0; c < 128; ++c) ASSERT_EQ(read.data[r * 128 + c], written[r][c]);
  }
  EXPECT_EQ(db.ReadDescriptors(2).rows, 0u);  // no row
  EXPECT_EQ(db.ReadDescriptors(99).rows, 0u);
}

TEST(Database, SummaryEqualsWhatSqliteCounts) {
  TempDir dir;
  std::mt19937 rng(4);
  const std::string path = dir.File("db.db");
  {
    Database db = Database::Create(path);
    FillSampleDatabase(&db, rng);
  }
  const DatabaseSummary s = Database::Open(path).Summary();
  EXPECT_EQ(s.num_cameras, static_cast<size_t>(RawQuery(path, "SELECT COUNT(*) FROM cameras")));
  EXPECT_EQ(s.num_images, 4u);
  EXPECT_EQ(s.num_keypoints, static_cast<size_t>(RawQuery(path, "SELECT SUM(rows) FROM keypoints")));
  EXPECT_EQ(s.num_keypoints, 50u + 60 + 70 + 80);
  EXPECT_EQ(s.num_matched_pairs, 6u);
  EXPECT_EQ(s.num_matches, static_cast<size_t>(RawQuery(path, "SELECT SUM(rows) FROM matches")));
  EXPECT_EQ(s.num_verified_pairs, 3u);  // the UNDEFINED row has no inliers
  EXPECT_EQ(s.num_inlier_matches, 12u + 8 + 5);
  ASSERT_EQ(s.verified_pairs_by_config.size(), 1u);
  EXPECT_EQ(s.verified_pairs_by_config.at("CALIBRATED"), 3u);
}

TEST(Database, ToleratesLaterColmapSchemas) {
  TempDir dir;
  std::mt19937 rng(5);
  const std::string path = dir.File("db40.db");
  {
    Database db = Database::Create(path);
    FillSampleDatabase(&db, rng);
  }
  // What COLMAP 3.10, 3.12 and 4.0 add: new tables, a descriptors column and
  // NULL geometry blobs.
  RawExec(path, R"sql(
    CREATE TABLE pose_priors (image_id INTEGER PRIMARY KEY NOT NULL, position BLOB,
      coordinate_system INTEGER NOT NULL, position_covariance BLOB);
    CREATE TABLE rigs (rig_id INTEGER PRIMARY KEY NOT NULL, ref_sensor_id INTEGER NOT NULL,
      ref_sensor_type INTEGER NOT NULL);
    CREATE TABLE rig_sensors (rig_id INTEGER NOT NULL, sensor_id INTEGER NOT NULL,
      sensor_type INTEGER NOT NULL, sensor_from_rig BLOB);
    CREATE TABLE frames (frame_id INTEGER PRIMARY KEY NOT NULL, rig_id INTEGER NOT NULL);
    CREATE TABLE frame_data (frame_id INTEGER NOT NULL, data_id INTEGER NOT NULL,
      sensor_id INTEGER NOT NULL, sensor_type INTEGER NOT NULL);
    INSERT INTO rigs VALUES (1, 1, 0);
    ALTER TABLE descriptors ADD COLUMN type INTEGER NOT NULL DEFAULT 0;
    UPDATE two_view_geometries SET F = NULL, E = NULL, H = NULL, qvec = NULL, tvec = NULL
      WHERE pair_id = 2147483650;
    PRAGMA user_version = 4000;
  )sql");
  Database db = Database::Open(path, Database::Mode::kReadWrite);
  EXPECT_EQ(db.UserVersion(), 4000);
  const auto g = db.ReadTwoViewGeometry(1, 3);
  ASSERT_TRUE(g.has_value());
  EXPECT_FALSE(g->F.has_value());
  EXPECT_FALSE(g->cam2_from_cam1_rotation.has_value());
  EXPECT_EQ(g->inlier_matches.size(), 8u);
  EXPECT_EQ(db.Summary().num_verified_pairs, 3u);
  // An update keeps the later version's tables and NULL blobs intact.
  db.UpdateTwoViewGeometries({{ImagePairToPairId(1, 3), 1, {}}});
  EXPECT_EQ(RawQuery(path, "SELECT COUNT(*) FROM rigs"), 1);
  EXPECT_EQ(RawQuery(path, "SELECT F IS NULL FROM two_view_geometries WHERE pair_id = 2147483650"), 1);
  EXPECT_EQ(db.RestoreTwoViewGeometries(), 1u);
  EXPECT_EQ(db.ReadTwoViewGeometry(1, 3)->inlier_matches.size(), 8u);
  EXPECT_FALSE(db.ReadTwoViewGeometry(1, 3)->F.has_value());
}

TEST(Database, UpdateKeepsTheOriginalRowsForRestore) {
  TempDir dir;
  std::mt19937 rng(6);
  const std::string path = dir.File("db.db");
  {
    Database db = Database::Create(path);
    FillSampleDatabase(&db, rng);
  }
  Database db = Database::Open(path, Database::Mode::kReadWrite);
  const std::vector<TwoViewGeometryRow> original = db.ReadAllTwoViewGeometries();
  const int degenerate = static_cast<int>(TwoViewGeometryConfig::kDegenerate);
  db.UpdateTwoViewGeometries({{ImagePairToPairId(1, 2), degenerate, {}},
                              {ImagePairToPairId(2, 3), degenerate, {{1, 2}}}});
  EXPECT_EQ(db.NumBackedUpTwoViewGeometries(), 2u);
  const auto changed = db.ReadTwoViewGeometry(1, 2);
  EXPECT_EQ(changed->config, degenerate);
  EXPECT_TRUE(changed->inlier_matches.empty());
  EXPECT_TRUE(changed->F.has_value());  // the rest of the row is kept
  EXPECT_EQ(db.ReadTwoViewGeometry(2, 3)->inlier_matches, (FeatureMatches{{1, 2}}));
  // A second update of the same pair keeps the first original in the backup.
  db.UpdateTwoViewGeometries({{ImagePairToPairId(1, 2), 2, {{3, 4}}}});
  EXPECT_EQ(db.NumBackedUpTwoViewGeometries(), 2u);
  // A pair without a row changes nothing, not even the rows before it.
  EXPECT_THROW(db.UpdateTwoViewGeometries({{ImagePairToPairId(1, 3), degenerate, {}},
                                           {ImagePairToPairId(3, 4), degenerate, {}}}),
               DatabaseError);
  EXPECT_EQ(db.ReadTwoViewGeometry(1, 3)->config, 2);
  EXPECT_EQ(db.NumBackedUpTwoViewGeometries(), 2u);

  EXPECT_EQ(db.RestoreTwoViewGeometries(), 2u);
  EXPECT_FALSE(db.HasTable(Database::kTwoViewGeometriesBackupTable));
  const std::vector<TwoViewGeometryRow> restored = db.ReadAllTwoViewGeometries();
  ASSERT_EQ(restored.size(), original.size());
  for (size_t i = 0; i < original.size(); ++i) {
    EXPECT_EQ(restored[i].pair_id, original[i].pair_id);
    ExpectSameGeometry(restored[i].geometry, original[i].geometry);
  }
  EXPECT_EQ(db.RestoreTwoViewGeometries(), 0u);  // nothing left to restore
}

TEST(Database, CameraUpdatesKeepTheOriginalRowsForRestore) {
  TempDir dir;
  std::mt19937 rng(8);
  const std::string path = dir.File("db.db");
  {
    Database db = Database::Create(path);
    FillSampleDatabase(&db, rng);
  }
  Database db = Database::Open(path, Database::Mode::kReadWrite);
  const std::vector<Camera> original = db.ReadAllCameras();
  Camera changed = original[1];
  changed.model_id = CameraModelId::kPinhole;
  changed.params = {600, 601, 320, 240};
  db.UpdateCamerasWithBackup({changed});
  EXPECT_EQ(db.ReadAllCameras()[1].params, changed.params);
  // Changing it again keeps the first original; an unknown camera changes nothing.
  changed.params = {700, 701, 320, 240};
  Camera unknown = changed;
  unknown.camera_id = 99;
  EXPECT_THROW(db.UpdateCamerasWithBackup({changed, unknown}), DatabaseError);
  EXPECT_EQ(db.ReadAllCameras()[1].params, (std::vector<double>{600, 601, 320, 240}));
  EXPECT_EQ(db.RestoreCameras(), 1u);
  const std::vector<Camera> restored = db.ReadAllCameras();
  ASSERT_EQ(restored.size(), original.size());
  for (size_t i = 0; i < original.size(); ++i) {
    EXPECT_EQ(restored[i].model_id, original[i].model_id);
    EXPECT_EQ(restored[i].params, original[i].params);
  }
  EXPECT_FALSE(db.HasTable(Database::kCamerasBackupTable));
  EXPECT_EQ(db.RestoreCameras(), 0u);
}

TEST(Database, ReadOnlyRefusesWrites) {
  TempDir dir;
  const std::string path = dir.File("db.db");
  Database::Create(path);
  Database db = Database::Open(path, Database::Mode::kReadOnly);
  EXPECT_THROW(db.WriteImage({0, "a.png", 1}), DatabaseError);
  EXPECT_THROW(db.UpdateTwoViewGeometries({}), DatabaseError);
}

// Expects `fn` to throw a DatabaseError whose message holds every needle.
template <typename Fn>
void ExpectErrorMentions(Fn fn, const std::vector<std::string>& needles) {
  try {
    fn();
    ADD_FAILURE() << "no error thrown";
  } catch (const DatabaseError& e) {
    for (const std::string& needle : needles) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos)
          << "message '" << e.what() << "' lacks '" << needle << "'";
    }
  }
}

TEST(Database, BadFilesGiveMessagesNamingFileAndProblem) {
  TempDir dir;
  const std::string missing = dir.File("missing.db");
  ExpectErrorMentions([&] { Database::Open(missing); }, {missing, "does not exist"});

  const std::string text = dir.File("notes.db");
  test::WriteStringToFile(text, "this is not an SQLite file, just some text\n");
  ExpectErrorMentions([&] { Database::Open(text); }, {text, "not a COLMAP database"});

  ExpectErrorMentions([&] { Database::Open(dir.path()); }, {dir.path(), "not a regular file"});

  const std::string no_tvg = dir.File("no_tvg.db");
  Database::Create(no_tvg);
  RawExec(no_tvg, "DROP TABLE two_view_geometries");
  ExpectErrorMentions([&] { Database::Open(no_tvg); }, {no_tvg, "two_view_geometries", "missing"});

  const std::string old_schema = dir.File("old.db");
  Database::Create(old_schema);
  RawExec(old_schema, "DROP TABLE two_view_geometries; CREATE TABLE two_view_geometries "
                      "(pair_id INTEGER PRIMARY KEY, rows INTEGER, cols INTEGER, data BLOB)");
  ExpectErrorMentions([&] { Database::Open(old_schema); }, {old_schema, "config"});

  ExpectErrorMentions([&] { Database::Create(text); }, {text, "exists"});
}

// Issue 14, class 7: a database locked by another writer was "not a COLMAP
// database". (A WAL database in a read-only folder gets its own message too;
// root reads any folder, so that case is checked only when not root.)
TEST(Database, ALockedDatabaseIsNamedAsLockedNotAsForeign) {
  TempDir dir;
  const std::string path = dir.File("db.db");
  Database::Create(path);
  sqlite3* writer = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &writer), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(writer, "BEGIN EXCLUSIVE", nullptr, nullptr, nullptr), SQLITE_OK);
  ExpectErrorMentions([&] { Database::Open(path); }, {path, "locked by another process"});
  sqlite3_exec(writer, "COMMIT", nullptr, nullptr, nullptr);
  sqlite3_close(writer);
  EXPECT_NO_THROW(Database::Open(path));

  if (geteuid() == 0) return;
  const std::string folder = dir.File("ro");
  std::filesystem::create_directory(folder);
  const std::string wal = folder + "/wal.db";
  Database::Create(wal);
  RawExec(wal, "PRAGMA journal_mode=WAL");
  std::filesystem::permissions(folder, std::filesystem::perms::owner_read |
                                           std::filesystem::perms::owner_exec);
  ExpectErrorMentions([&] { Database::Open(wal); }, {wal, "WAL mode", "not writable"});
  std::filesystem::permissions(folder, std::filesystem::perms::owner_all);
}

TEST(Database, CorruptRowsGiveMessagesNamingTheRecord) {
  TempDir dir;
  std::mt19937 rng(7);
  const std::string path = dir.File("db.db");
  {
    Database db = Database::Create(path);
    FillSampleDatabase(&db, rng);
  }
  RawExec(path, "UPDATE cameras SET model = 42 WHERE camera_id = 2");
  const Database db = Database::Open(path);
  ExpectErrorMentions([&] { db.ReadAllCameras(); }, {path, "camera_id 2", "42"});

  RawExec(path, "UPDATE cameras SET model = 1 WHERE camera_id = 2");
  ExpectErrorMentions([&] { db.ReadAllCameras(); }, {path, "camera_id 2", "PINHOLE"});

  RawExec(path, "UPDATE matches SET rows = 99 WHERE pair_id = 2147483649");
  ExpectErrorMentions([&] { db.ReadMatches(1, 2); }, {path, "matches", "2147483649", "bytes"});

  RawExec(path, "UPDATE two_view_geometries SET data = NULL WHERE pair_id = 2147483649");
  ExpectErrorMentions([&] { db.ReadAllTwoViewGeometries(); },
                      {path, "two_view_geometries", "2147483649", "NULL"});

  RawExec(path, "UPDATE keypoints SET cols = 3 WHERE image_id = 1");
  ExpectErrorMentions([&] { db.ReadKeypoints(1); }, {path, "keypoints", "image_id 1", "columns"});

  // Issue 14, class 4: rows x cols x 4 bytes wrapped to 0, so an empty blob
  // passed the size check and 2^62 matches were allocated (std::length_error).
  RawExec(path, "UPDATE matches SET rows = 4611686018427387904, data = x'' "
                "WHERE pair_id = 2147483649");
  ExpectErrorMentions([&] { db.ReadMatches(1, 2); },
                      {path, "matches", "2147483649", "4611686018427387904 x 2 overflows"});
  RawExec(path, "UPDATE keypoints SET rows = 3074457345618258603, cols = 6, data = x'' "
                "WHERE image_id = 1");
  ExpectErrorMentions([&] { db.ReadKeypoints(1); }, {path, "keypoints", "overflows"});
}

}  // namespace
}  // namespace colmap_lidar
