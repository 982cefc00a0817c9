#include "colmap_ext/database.h"

#include <sqlite3.h>

#include <cstring>
#include <filesystem>
#include <set>
#include <sstream>

namespace colmap_lidar {
namespace {

// Tables and columns this project reads; any COLMAP version from 3.8 on has
// them. A database that lacks one is from an older or a foreign program.
const std::vector<std::pair<std::string, std::vector<std::string>>>&
RequiredSchema() {
  static const std::vector<std::pair<std::string, std::vector<std::string>>>
      schema = {
          {"cameras",
           {"camera_id", "model", "width", "height", "params",
            "prior_focal_length"}},
          {"images", {"image_id", "name", "camera_id"}},
          {"keypoints", {"image_id", "rows", "cols", "data"}},
          {"matches", {"pair_id", "rows", "cols", "data"}},
          {"two_view_geometries",
           {"pair_id", "rows", "cols", "data", "config", "F", "E", "H", "qvec",
            "tvec"}},
      };
  return schema;
}

// COLMAP 3.8's schema (`colmap database_creator`), user_version 3800.
const char* const kCreateSchemaSql = R"sql(
CREATE TABLE IF NOT EXISTS cameras (
  camera_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL,
  model INTEGER NOT NULL, width INTEGER NOT NULL, height INTEGER NOT NULL,
  params BLOB, prior_focal_length INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS images (
  image_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL,
  name TEXT NOT NULL UNIQUE, camera_id INTEGER NOT NULL,
  prior_qw REAL, prior_qx REAL, prior_qy REAL, prior_qz REAL,
  prior_tx REAL, prior_ty REAL, prior_tz REAL,
  CONSTRAINT image_id_check CHECK(image_id >= 0 and image_id < 2147483647),
  FOREIGN KEY(camera_id) REFERENCES cameras(camera_id));
CREATE UNIQUE INDEX IF NOT EXISTS index_name ON images(name);
CREATE TABLE IF NOT EXISTS keypoints (
  image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL,
  cols INTEGER NOT NULL, data BLOB,
  FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS descriptors (
  image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL,
  cols INTEGER NOT NULL, data BLOB,
  FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS matches (
  pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL,
  cols INTEGER NOT NULL, data BLOB);
CREATE TABLE IF NOT EXISTS two_view_geometries (
  pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL,
  cols INTEGER NOT NULL, data BLOB, config INTEGER NOT NULL,
  F BLOB, E BLOB, H BLOB, qvec BLOB, tvec BLOB);
PRAGMA user_version = 3800;
)sql";

// A prepared statement bound to one database, finalised on destruction.
class Statement {
 public:
  Statement(sqlite3* db, const std::string& db_path, const std::string& sql)
      : db_(db), db_path_(db_path) {
    if (sqlite3_prepare_v2(db, sql.c_str(), -1, &stmt_, nullptr) != SQLITE_OK) {
      throw DatabaseError(db_path + ": " + sqlite3_errmsg(db) +
                          " (in SQL: " + sql + ")");
    }
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  // True while a row is available; throws on error.
  bool Step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw DatabaseError(db_path_ + ": " + sqlite3_errmsg(db_) + " (in SQL: " +
                        sqlite3_sql(stmt_) + ")");
  }
  void Reset() {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }

  void BindInt64(int i, int64_t v) { Check(sqlite3_bind_int64(stmt_, i, v)); }
  void BindText(int i, const std::string& v) {
    Check(sqlite3_bind_text(stmt_, i, v.c_str(), -1, SQLITE_TRANSIENT));
  }
  void BindBlob(int i, const void* data, size_t bytes) {
    if (bytes == 0) {
      Check(sqlite3_bind_zeroblob(stmt_, i, 0));
    } else {
      Check(sqlite3_bind_blob64(stmt_, i, data, bytes, SQLITE_TRANSIENT));
    }
  }
  void BindNull(int i) { Check(sqlite3_bind_null(stmt_, i)); }

  int64_t Int64(int i) const { return sqlite3_column_int64(stmt_, i); }
  std::string Text(int i) const {
    const unsigned char* text = sqlite3_column_text(stmt_, i);
    return text ? reinterpret_cast<const char*>(text) : "";
  }
  bool IsNull(int i) const { return sqlite3_column_type(stmt_, i) == SQLITE_NULL; }
  const void* Blob(int i) const { return sqlite3_column_blob(stmt_, i); }
  size_t Bytes(int i) const { return static_cast<size_t>(sqlite3_column_bytes(stmt_, i)); }

 private:
  void Check(int rc) {
    if (rc != SQLITE_OK) {
      throw DatabaseError(db_path_ + ": cannot bind value: " + sqlite3_errmsg(db_));
    }
  }

  sqlite3* db_;
  std::string db_path_;
  sqlite3_stmt* stmt_ = nullptr;
};

// Copies a blob of rows x cols values of T out of column `col`, checking
// that its size matches. `where` names the record for messages.
template <typename T>
std::vector<T> ReadBlob(const Statement& stmt, int col, int64_t rows,
                        int64_t cols, const std::string& where) {
  if (rows < 0 || cols < 0) {
    throw DatabaseError(where + ": negative size " + std::to_string(rows) +
                        " x " + std::to_string(cols));
  }
  // rows x cols x sizeof(T) checked before any use: a product that wraps
  // would pass the size check with a small blob (issue 14, class 4).
  size_t count = 0, expected_bytes = 0;
  if (__builtin_mul_overflow(static_cast<size_t>(rows), static_cast<size_t>(cols), &count) ||
      __builtin_mul_overflow(count, sizeof(T), &expected_bytes)) {
    throw DatabaseError(where + ": size " + std::to_string(rows) + " x " +
                        std::to_string(cols) + " overflows");
  }
  const size_t bytes = stmt.Bytes(col);
  if (count == 0) return {};
  if (stmt.IsNull(col)) {
    throw DatabaseError(where + ": data is NULL but the row says " +
                        std::to_string(rows) + " x " + std::to_string(cols));
  }
  if (bytes != expected_bytes) {
    throw DatabaseError(where + ": data has " + std::to_string(bytes) +
                        " bytes, expected " + std::to_string(expected_bytes) +
                        " for " + std::to_string(rows) + " x " +
                        std::to_string(cols) + " values of " +
                        std::to_string(sizeof(T)) + " bytes");
  }
  std::vector<T> values(count);
  std::memcpy(values.data(), stmt.Blob(col), bytes);
  return values;
}

FeatureMatches ReadMatchesBlob(const Statement& stmt, int rows_col,
                               const std::string& where) {
  const int64_t rows = stmt.Int64(rows_col);
  const int64_t cols = stmt.Int64(rows_col + 1);
  if (rows > 0 && cols != 2) {
    throw DatabaseError(where + ": matches must have 2 columns, found " +
                        std::to_string(cols));
  }
  const std::vector<uint32_t> data =
      ReadBlob<uint32_t>(stmt, rows_col + 2, rows, cols, where);
  FeatureMatches matches(static_cast<size_t>(rows));
  for (size_t i = 0; i < matches.size(); ++i) {
    matches[i].point2D_idx1 = data[2 * i];
    matches[i].point2D_idx2 = data[2 * i + 1];
  }
  return matches;
}

std::vector<uint32_t> FlattenMatches(const FeatureMatches& matches) {
  std::vector<uint32_t> data;
  data.reserve(2 * matches.size());
  for (const FeatureMatch& m : matches) {
    data.push_back(m.point2D_idx1);
    data.push_back(m.point2D_idx2);
  }
  return data;
}

// Optional fixed-size blob of doubles: absent if NULL or empty.
template <int N>
std::optional<Eigen::Matrix<double, N, 1>> ReadOptionalDoubles(
    const Statement& stmt, int col, const std::string& where) {
  if (stmt.IsNull(col) || stmt.Bytes(col) == 0) return std::nullopt;
  const std::vector<double> v = ReadBlob<double>(stmt, col, N, 1, where);
  return Eigen::Map<const Eigen::Matrix<double, N, 1>>(v.data());
}

std::optional<Eigen::Matrix3d> ReadOptionalMatrix3(const Statement& stmt,
                                                   int col,
                                                   const std::string& where) {
  const auto v = ReadOptionalDoubles<9>(stmt, col, where);
  if (!v) return std::nullopt;
  // Stored row-major.
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(v->data());
}

// Reads the two_view_geometries columns pair_id, rows, cols, data, config, F,
// E, H, qvec, tvec (in this order, starting at column 0).
TwoViewGeometryRow ReadTwoViewGeometryRow(const Statement& stmt,
                                          const std::string& db_path) {
  TwoViewGeometryRow row;
  row.pair_id = static_cast<uint64_t>(stmt.Int64(0));
  std::tie(row.image_id1, row.image_id2) = PairIdToImagePair(row.pair_id);
  const std::string where = db_path + ": two_view_geometries: pair_id " +
                            std::to_string(row.pair_id) + " (images " +
                            std::to_string(row.image_id1) + ", " +
                            std::to_string(row.image_id2) + ")";
  TwoViewGeometry& g = row.geometry;
  g.inlier_matches = ReadMatchesBlob(stmt, 1, where);
  g.config = static_cast<int>(stmt.Int64(4));
  g.F = ReadOptionalMatrix3(stmt, 5, where + " F");
  g.E = ReadOptionalMatrix3(stmt, 6, where + " E");
  g.H = ReadOptionalMatrix3(stmt, 7, where + " H");
  if (const auto q = ReadOptionalDoubles<4>(stmt, 8, where + " qvec")) {
    g.cam2_from_cam1_rotation = Eigen::Quaterniond((*q)(0), (*q)(1), (*q)(2), (*q)(3));
  }
  g.cam2_from_cam1_translation = ReadOptionalDoubles<3>(stmt, 9, where + " tvec");
  return row;
}

void BindOptionalMatrix3(Statement& stmt, int col,
                         const std::optional<Eigen::Matrix3d>& m) {
  if (!m) {
    stmt.BindNull(col);
    return;
  }
  const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> row_major = *m;
  stmt.BindBlob(col, row_major.data(), 9 * sizeof(double));
}

TwoViewGeometry Inverted(TwoViewGeometry g) {
  for (FeatureMatch& m : g.inlier_matches) std::swap(m.point2D_idx1, m.point2D_idx2);
  if (g.F) g.F = g.F->transpose().eval();
  if (g.E) g.E = g.E->transpose().eval();
  if (g.H) g.H = g.H->inverse().eval();
  if (g.cam2_from_cam1_rotation && g.cam2_from_cam1_translation) {
    const Eigen::Quaterniond inv = g.cam2_from_cam1_rotation->conjugate();
    g.cam2_from_cam1_translation = -(inv * *g.cam2_from_cam1_translation);
    g.cam2_from_cam1_rotation = inv;
  }
  return g;
}

}  // namespace

const char* const Database::kTwoViewGeometriesBackupTable =
    "colmap_lidar_two_view_geometries_backup";
const char* const Database::kCamerasBackupTable = "colmap_lidar_cameras_backup";

uint64_t ImagePairToPairId(uint32_t image_id1, uint32_t image_id2) {
  if (image_id1 > image_id2) std::swap(image_id1, image_id2);
  return kMaxNumImages * image_id1 + image_id2;
}

std::pair<uint32_t, uint32_t> PairIdToImagePair(uint64_t pair_id) {
  const uint32_t image_id2 = static_cast<uint32_t>(pair_id % kMaxNumImages);
  const uint32_t image_id1 =
      static_cast<uint32_t>((pair_id - image_id2) / kMaxNumImages);
  return {image_id1, image_id2};
}

std::string TwoViewGeometryConfigName(int config) {
  static const char* const kNames[] = {
      "UNDEFINED", "DEGENERATE", "CALIBRATED", "UNCALIBRATED", "PLANAR",
      "PANORAMIC", "PLANAR_OR_PANORAMIC", "WATERMARK", "MULTIPLE",
      "CALIBRATED_RIG"};
  if (config >= 0 && config < static_cast<int>(std::size(kNames))) {
    return kNames[config];
  }
  return "UNKNOWN_" + std::to_string(config);
}

Database::Database(std::string path, sqlite3* db, Mode mode)
    : path_(std::move(path)), db_(db), mode_(mode) {}

Database::Database(Database&& other) noexcept
    : path_(std::move(other.path_)), db_(other.db_), mode_(other.mode_) {
  other.db_ = nullptr;
}

Database& Database::operator=(Database&& other) noexcept {
  if (this != &other) {
    if (db_) sqlite3_close(db_);
    path_ = std::move(other.path_);
    db_ = other.db_;
    mode_ = other.mode_;
    other.db_ = nullptr;
  }
  return *this;
}

Database::~Database() {
  if (db_) sqlite3_close(db_);
}

Database Database::Open(const std::string& path, Mode mode) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    throw DatabaseError(path + ": database file does not exist");
  }
  if (!fs::is_regular_file(path, ec)) {
    throw DatabaseError(path + ": not a regular file (a COLMAP database is one "
                        "SQLite file)");
  }
  sqlite3* db = nullptr;
  const int flags = mode == Mode::kReadOnly ? SQLITE_OPEN_READONLY
                                            : SQLITE_OPEN_READWRITE;
  if (sqlite3_open_v2(path.c_str(), &db, flags, nullptr) != SQLITE_OK) {
    const std::string msg = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    throw DatabaseError(path + ": cannot open database: " + msg);
  }
  Database database(path, db, mode);
  sqlite3_busy_timeout(db, 10000);
  // The first read tells a non-SQLite file apart ("file is not a database"),
  // and a database locked by another writer or one in WAL mode that cannot
  // be read here (issue 14, class 7: all three were "not a COLMAP database").
  try {
    database.UserVersion();
  } catch (const DatabaseError&) {
    const int code = sqlite3_errcode(db) & 0xff;
    const std::string why = sqlite3_errmsg(db);
    if (code == SQLITE_BUSY || code == SQLITE_LOCKED) {
      throw DatabaseError(path + ": the database is locked by another process (a COLMAP or "
                          "colmap-lidar run still writing it?); try again when it has "
                          "finished (" + why + ")");
    }
    if (code == SQLITE_CANTOPEN || code == SQLITE_READONLY) {
      throw DatabaseError(path + ": cannot read the database: in WAL mode SQLite needs to "
                          "create " + fs::path(path).filename().string() + "-shm (or -wal) "
                          "beside it, and its folder is not writable; copy it to a writable "
                          "folder or run `sqlite3 DB 'PRAGMA journal_mode=DELETE'` where it "
                          "was made (" + why + ")");
    }
    throw DatabaseError(path + ": not a COLMAP database: " + why);
  }
  for (const auto& [table, columns] : RequiredSchema()) {
    if (!database.HasTable(table)) {
      throw DatabaseError(path + ": not a COLMAP database: table '" + table +
                          "' is missing");
    }
    std::set<std::string> present;
    Statement info(db, path, "PRAGMA table_info(" + table + ")");
    while (info.Step()) present.insert(info.Text(1));
    for (const std::string& column : columns) {
      if (present.count(column) == 0) {
        throw DatabaseError(path + ": table '" + table + "' has no column '" +
                            column + "' (written by a COLMAP version older "
                            "than 3.8, or not by COLMAP)");
      }
    }
  }
  return database;
}

Database Database::Create(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::exists(path, ec)) {
    throw DatabaseError(path + ": cannot create database: file exists");
  }
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE,
                      nullptr) != SQLITE_OK) {
    const std::string msg = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    throw DatabaseError(path + ": cannot create database: " + msg);
  }
  Database database(path, db, Mode::kReadWrite);
  database.Exec(kCreateSchemaSql);
  return database;
}

void Database::Exec(const std::string& sql) const {
  char* error = nullptr;
  if (sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &error) != SQLITE_OK) {
    const std::string msg = error ? error : sqlite3_errmsg(db_);
    sqlite3_free(error);
    throw DatabaseError(path_ + ": " + msg);
  }
}

void Database::CheckWritable(const char* what) const {
  if (mode_ != Mode::kReadWrite) {
    throw DatabaseError(path_ + ": cannot " + what +
                        ": database was opened read-only");
  }
}

int Database::UserVersion() const {
  Statement stmt(db_, path_, "PRAGMA user_version");
  return stmt.Step() ? static_cast<int>(stmt.Int64(0)) : 0;
}

bool Database::HasTable(const std::string& table) const {
  Statement stmt(db_, path_,
                 "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?");
  stmt.BindText(1, table);
  return stmt.Step();
}

DatabaseSummary Database::Summary() const {
  auto count = [this](const std::string& sql) -> size_t {
    Statement stmt(db_, path_, sql);
    return stmt.Step() ? static_cast<size_t>(stmt.Int64(0)) : 0;
  };
  DatabaseSummary s;
  s.user_version = UserVersion();
  s.num_cameras = count("SELECT COUNT(*) FROM cameras");
  s.num_images = count("SELECT COUNT(*) FROM images");
  s.num_keypoints = count("SELECT COALESCE(SUM(rows), 0) FROM keypoints");
  s.num_matched_pairs = count("SELECT COUNT(*) FROM matches WHERE rows > 0");
  s.num_matches = count("SELECT COALESCE(SUM(rows), 0) FROM matches");
  s.num_verified_pairs =
      count("SELECT COUNT(*) FROM two_view_geometries WHERE rows > 0");
  s.num_inlier_matches =
      count("SELECT COALESCE(SUM(rows), 0) FROM two_view_geometries");
  Statement by_config(db_, path_,
                      "SELECT config, COUNT(*) FROM two_view_geometries "
                      "WHERE rows > 0 GROUP BY config ORDER BY config");
  while (by_config.Step()) {
    s.verified_pairs_by_config[TwoViewGeometryConfigName(
        static_cast<int>(by_config.Int64(0)))] =
        static_cast<size_t>(by_config.Int64(1));
  }
  return s;
}

std::vector<Camera> Database::ReadAllCameras() const {
  Statement stmt(db_, path_,
                 "SELECT camera_id, model, width, height, params, "
                 "prior_focal_length FROM cameras ORDER BY camera_id");
  std::vector<Camera> cameras;
  while (stmt.Step()) {
    Camera camera;
    camera.camera_id = static_cast<uint32_t>(stmt.Int64(0));
    const std::string where =
        path_ + ": cameras: camera_id " + std::to_string(camera.camera_id);
    try {
      camera.model_id = CameraModelIdFromInt(static_cast<int>(stmt.Int64(1)));
    } catch (const std::invalid_argument& e) {
      throw DatabaseError(where + ": " + e.what());
    }
    if (stmt.Int64(2) < 0 || stmt.Int64(3) < 0) {
      throw DatabaseError(where + ": negative image size");
    }
    camera.width = static_cast<uint64_t>(stmt.Int64(2));
    camera.height = static_cast<uint64_t>(stmt.Int64(3));
    const size_t num_params = static_cast<size_t>(CameraModelNumParams(camera.model_id));
    if (stmt.Bytes(4) != num_params * sizeof(double)) {
      throw DatabaseError(where + ": model " + camera.ModelName() + " needs " +
                          std::to_string(num_params) + " params, the blob has " +
                          std::to_string(stmt.Bytes(4)) + " bytes");
    }
    camera.params = ReadBlob<double>(stmt, 4, static_cast<int64_t>(num_params), 1, where);
    camera.has_prior_focal_length = stmt.Int64(5) != 0;
    cameras.push_back(std::move(camera));
  }
  return cameras;
}

std::vector<DatabaseImage> Database::ReadAllImages() const {
  Statement stmt(db_, path_,
                 "SELECT image_id, name, camera_id FROM images ORDER BY image_id");
  std::vector<DatabaseImage> images;
  while (stmt.Step()) {
    DatabaseImage image;
    image.image_id = static_cast<uint32_t>(stmt.Int64(0));
    image.name = stmt.Text(1);
    image.camera_id = static_cast<uint32_t>(stmt.Int64(2));
    images.push_back(std::move(image));
  }
  return images;
}

std::vector<Keypoint> Database::ReadKeypoints(uint32_t image_id) const {
  Statement stmt(db_, path_,
                 "SELECT rows, cols, data FROM keypoints WHERE image_id = ?");
  stmt.BindInt64(1, image_id);
  if (!stmt.Step()) return {};
  const std::string where =
      path_ + ": keypoints: image_id " + std::to_string(image_id);
  const int64_t rows = stmt.Int64(0);
  const int64_t cols = stmt.Int64(1);
  if (rows > 0 && cols != 2 && cols != 4 && cols != 6) {
    throw DatabaseError(where + ": keypoints must have 2, 4 or 6 columns, found " +
                        std::to_string(cols));
  }
  const std::vector<float> data = ReadBlob<float>(stmt, 2, rows, cols, where);
  std::vector<Keypoint> keypoints(static_cast<size_t>(rows));
  for (size_t i = 0; i < keypoints.size(); ++i) {
    keypoints[i].x = data[i * cols];
    keypoints[i].y = data[i * cols + 1];
  }
  return keypoints;
}

Database::Descriptors Database::ReadDescriptors(uint32_t image_id) const {
  Statement stmt(db_, path_, "SELECT rows, cols, data FROM descriptors WHERE image_id = ?");
  stmt.BindInt64(1, image_id);
  Descriptors descriptors;
  if (!stmt.Step()) return descriptors;
  const std::string where = path_ + ": descriptors: image_id " + std::to_string(image_id);
  const int64_t rows = stmt.Int64(0);
  const int64_t cols = stmt.Int64(1);
  descriptors.data = ReadBlob<uint8_t>(stmt, 2, rows, cols, where);
  if (!descriptors.data.empty()) {
    descriptors.rows = static_cast<size_t>(rows);
    descriptors.cols = static_cast<size_t>(cols);
  }
  return descriptors;
}

FeatureMatches Database::ReadMatches(uint32_t image_id1,
                                     uint32_t image_id2) const {
  Statement stmt(db_, path_,
                 "SELECT rows, cols, data FROM matches WHERE pair_id = ?");
  const uint64_t pair_id = ImagePairToPairId(image_id1, image_id2);
  stmt.BindInt64(1, static_cast<int64_t>(pair_id));
  if (!stmt.Step()) return {};
  FeatureMatches matches = ReadMatchesBlob(
      stmt, 0, path_ + ": matches: pair_id " + std::to_string(pair_id));
  if (image_id1 > image_id2) {
    for (FeatureMatch& m : matches) std::swap(m.point2D_idx1, m.point2D_idx2);
  }
  return matches;
}

std::vector<MatchesRow> Database::ReadAllMatches() const {
  Statement stmt(db_, path_,
                 "SELECT pair_id, rows, cols, data FROM matches ORDER BY pair_id");
  std::vector<MatchesRow> rows;
  while (stmt.Step()) {
    MatchesRow row;
    row.pair_id = static_cast<uint64_t>(stmt.Int64(0));
    std::tie(row.image_id1, row.image_id2) = PairIdToImagePair(row.pair_id);
    row.matches = ReadMatchesBlob(
        stmt, 1, path_ + ": matches: pair_id " + std::to_string(row.pair_id));
    rows.push_back(std::move(row));
  }
  return rows;
}

std::optional<TwoViewGeometry> Database::ReadTwoViewGeometry(
    uint32_t image_id1, uint32_t image_id2) const {
  Statement stmt(db_, path_,
                 "SELECT pair_id, rows, cols, data, config, F, E, H, qvec, tvec "
                 "FROM two_view_geometries WHERE pair_id = ?");
  stmt.BindInt64(1, static_cast<int64_t>(ImagePairToPairId(image_id1, image_id2)));
  if (!stmt.Step()) return std::nullopt;
  TwoViewGeometry g = ReadTwoViewGeometryRow(stmt, path_).geometry;
  return image_id1 > image_id2 ? Inverted(std::move(g)) : g;
}

std::vector<TwoViewGeometryRow> Database::ReadAllTwoViewGeometries() const {
  Statement stmt(db_, path_,
                 "SELECT pair_id, rows, cols, data, config, F, E, H, qvec, tvec "
                 "FROM two_view_geometries ORDER BY pair_id");
  std::vector<TwoViewGeometryRow> rows;
  while (stmt.Step()) rows.push_back(ReadTwoViewGeometryRow(stmt, path_));
  return rows;
}

uint32_t Database::WriteCamera(const Camera& camera) {
  CheckWritable("write a camera");
  try {
    camera.CheckParams();
  } catch (const std::invalid_argument& e) {
    throw DatabaseError(path_ + ": cannot write camera: " + e.what());
  }
  Statement stmt(db_, path_,
                 "INSERT INTO cameras(camera_id, model, width, height, params, "
                 "prior_focal_length) VALUES(?, ?, ?, ?, ?, ?)");
  if (camera.camera_id == 0) {
    stmt.BindNull(1);
  } else {
    stmt.BindInt64(1, camera.camera_id);
  }
  stmt.BindInt64(2, static_cast<int>(camera.model_id));
  stmt.BindInt64(3, static_cast<int64_t>(camera.width));
  stmt.BindInt64(4, static_cast<int64_t>(camera.height));
  stmt.BindBlob(5, camera.params.data(), camera.params.size() * sizeof(double));
  stmt.BindInt64(6, camera.has_prior_focal_length ? 1 : 0);
  stmt.Step();
  return static_cast<uint32_t>(sqlite3_last_insert_rowid(db_));
}

void Database::UpdateCamera(const Camera& camera) {
  CheckWritable("update a camera");
  try {
    camera.CheckParams();
  } catch (const std::invalid_argument& e) {
    throw DatabaseError(path_ + ": cannot update camera: " + e.what());
  }
  Statement stmt(db_, path_,
                 "UPDATE cameras SET model = ?, width = ?, height = ?, params = ?, "
                 "prior_focal_length = ? WHERE camera_id = ?");
  stmt.BindInt64(1, static_cast<int>(camera.model_id));
  stmt.BindInt64(2, static_cast<int64_t>(camera.width));
  stmt.BindInt64(3, static_cast<int64_t>(camera.height));
  stmt.BindBlob(4, camera.params.data(), camera.params.size() * sizeof(double));
  stmt.BindInt64(5, camera.has_prior_focal_length ? 1 : 0);
  stmt.BindInt64(6, camera.camera_id);
  stmt.Step();
  if (sqlite3_changes(db_) != 1) {
    throw DatabaseError(path_ + ": cannot update camera " +
                        std::to_string(camera.camera_id) + ": no such camera");
  }
}

uint32_t Database::WriteImage(const DatabaseImage& image) {
  CheckWritable("write an image");
  Statement stmt(db_, path_,
                 "INSERT INTO images(image_id, name, camera_id) VALUES(?, ?, ?)");
  if (image.image_id == 0) {
    stmt.BindNull(1);
  } else {
    stmt.BindInt64(1, image.image_id);
  }
  stmt.BindText(2, image.name);
  stmt.BindInt64(3, image.camera_id);
  stmt.Step();
  return static_cast<uint32_t>(sqlite3_last_insert_rowid(db_));
}

void Database::WriteKeypoints(uint32_t image_id,
                              const std::vector<Keypoint>& keypoints) {
  CheckWritable("write keypoints");
  std::vector<float> data;
  data.reserve(2 * keypoints.size());
  for (const Keypoint& k : keypoints) {
    data.push_back(k.x);
    data.push_back(k.y);
  }
  Statement stmt(db_, path_,
                 "INSERT INTO keypoints(image_id, rows, cols, data) VALUES(?, ?, 2, ?)");
  stmt.BindInt64(1, image_id);
  stmt.BindInt64(2, static_cast<int64_t>(keypoints.size()));
  stmt.BindBlob(3, data.data(), data.size() * sizeof(float));
  stmt.Step();
}

void Database::WriteDescriptors(
    uint32_t image_id, const std::vector<std::array<uint8_t, 128>>& descriptors) {
  CheckWritable("write descriptors");
  Statement stmt(db_, path_,
                 "INSERT INTO descriptors(image_id, rows, cols, data) "
                 "VALUES(?, ?, 128, ?)");
  stmt.BindInt64(1, image_id);
  stmt.BindInt64(2, static_cast<int64_t>(descriptors.size()));
  stmt.BindBlob(3, descriptors.data(), descriptors.size() * 128);
  stmt.Step();
}

void Database::WriteMatches(uint32_t image_id1, uint32_t image_id2,
                            const FeatureMatches& matches) {
  CheckWritable("write matches");
  FeatureMatches ordered = matches;
  if (image_id1 > image_id2) {
    for (FeatureMatch& m : ordered) std::swap(m.point2D_idx1, m.point2D_idx2);
  }
  const std::vector<uint32_t> data = FlattenMatches(ordered);
  Statement stmt(db_, path_,
                 "INSERT INTO matches(pair_id, rows, cols, data) VALUES(?, ?, 2, ?)");
  stmt.BindInt64(1, static_cast<int64_t>(ImagePairToPairId(image_id1, image_id2)));
  stmt.BindInt64(2, static_cast<int64_t>(ordered.size()));
  stmt.BindBlob(3, data.data(), data.size() * sizeof(uint32_t));
  stmt.Step();
}

void Database::WriteTwoViewGeometry(uint32_t image_id1, uint32_t image_id2,
                                    const TwoViewGeometry& geometry) {
  CheckWritable("write a two-view geometry");
  const TwoViewGeometry g =
      image_id1 > image_id2 ? Inverted(geometry) : geometry;
  const std::vector<uint32_t> data = FlattenMatches(g.inlier_matches);
  Statement stmt(db_, path_,
                 "INSERT INTO two_view_geometries(pair_id, rows, cols, data, "
                 "config, F, E, H, qvec, tvec) VALUES(?, ?, 2, ?, ?, ?, ?, ?, ?, ?)");
  stmt.BindInt64(1, static_cast<int64_t>(ImagePairToPairId(image_id1, image_id2)));
  stmt.BindInt64(2, static_cast<int64_t>(g.inlier_matches.size()));
  stmt.BindBlob(3, data.data(), data.size() * sizeof(uint32_t));
  stmt.BindInt64(4, g.config);
  BindOptionalMatrix3(stmt, 5, g.F);
  BindOptionalMatrix3(stmt, 6, g.E);
  BindOptionalMatrix3(stmt, 7, g.H);
  if (g.cam2_from_cam1_rotation) {
    const Eigen::Quaterniond& q = *g.cam2_from_cam1_rotation;
    const double qvec[4] = {q.w(), q.x(), q.y(), q.z()};
    stmt.BindBlob(8, qvec, sizeof(qvec));
  } else {
    stmt.BindNull(8);
  }
  if (g.cam2_from_cam1_translation) {
    stmt.BindBlob(9, g.cam2_from_cam1_translation->data(), 3 * sizeof(double));
  } else {
    stmt.BindNull(9);
  }
  stmt.Step();
}

void Database::SaveOriginalRow(const std::string& table, const std::string& backup,
                               const std::string& key_column, int64_t key) {
  // The backup has the columns of the user's table, whatever the version,
  // and one row per key: only the first original is kept.
  Exec("CREATE TABLE IF NOT EXISTS " + backup + " AS SELECT * FROM " + table + " WHERE 0");
  Exec("CREATE UNIQUE INDEX IF NOT EXISTS " + backup + "_" + key_column + " ON " + backup +
       "(" + key_column + ")");
  Statement save(db_, path_,
                 "INSERT OR IGNORE INTO " + backup + " SELECT * FROM " + table + " WHERE " +
                     key_column + " = ?");
  save.BindInt64(1, key);
  save.Step();
}

size_t Database::RestoreFromBackup(const std::string& table, const std::string& backup) {
  if (!HasTable(backup)) return 0;
  size_t num_rows = 0;
  {
    Statement count(db_, path_, "SELECT COUNT(*) FROM " + backup);
    if (count.Step()) num_rows = static_cast<size_t>(count.Int64(0));
  }
  Exec("SAVEPOINT colmap_lidar_restore");
  try {
    Exec("INSERT OR REPLACE INTO " + table + " SELECT * FROM " + backup);
    Exec("DROP TABLE " + backup);
    Exec("RELEASE colmap_lidar_restore");
  } catch (...) {
    Exec("ROLLBACK TO colmap_lidar_restore");
    Exec("RELEASE colmap_lidar_restore");
    throw;
  }
  return num_rows;
}

void Database::UpdateTwoViewGeometries(
    const std::vector<TwoViewGeometryUpdate>& updates) {
  CheckWritable("update two_view_geometries");
  Exec("SAVEPOINT colmap_lidar_update");
  try {
    Statement update(db_, path_,
                     "UPDATE two_view_geometries SET config = ?, rows = ?, "
                     "cols = 2, data = ? WHERE pair_id = ?");
    for (const TwoViewGeometryUpdate& u : updates) {
      SaveOriginalRow("two_view_geometries", kTwoViewGeometriesBackupTable, "pair_id",
                      static_cast<int64_t>(u.pair_id));
      const std::vector<uint32_t> data = FlattenMatches(u.inlier_matches);
      update.Reset();
      update.BindInt64(1, u.config);
      update.BindInt64(2, static_cast<int64_t>(u.inlier_matches.size()));
      update.BindBlob(3, data.data(), data.size() * sizeof(uint32_t));
      update.BindInt64(4, static_cast<int64_t>(u.pair_id));
      update.Step();
      if (sqlite3_changes(db_) != 1) {
        const auto [id1, id2] = PairIdToImagePair(u.pair_id);
        throw DatabaseError(path_ + ": two_view_geometries has no row for pair_id " +
                            std::to_string(u.pair_id) + " (images " +
                            std::to_string(id1) + ", " + std::to_string(id2) +
                            "); nothing was changed");
      }
    }
    Exec("RELEASE colmap_lidar_update");
  } catch (...) {
    Exec("ROLLBACK TO colmap_lidar_update");
    Exec("RELEASE colmap_lidar_update");
    throw;
  }
}

void Database::UpdateCamerasWithBackup(const std::vector<Camera>& cameras) {
  CheckWritable("update cameras");
  Exec("SAVEPOINT colmap_lidar_update");
  try {
    for (const Camera& camera : cameras) {
      SaveOriginalRow("cameras", kCamerasBackupTable, "camera_id", camera.camera_id);
      UpdateCamera(camera);
    }
    Exec("RELEASE colmap_lidar_update");
  } catch (...) {
    Exec("ROLLBACK TO colmap_lidar_update");
    Exec("RELEASE colmap_lidar_update");
    throw;
  }
}

size_t Database::RestoreCameras() {
  CheckWritable("restore cameras");
  return RestoreFromBackup("cameras", kCamerasBackupTable);
}

size_t Database::NumBackedUpTwoViewGeometries() const {
  if (!HasTable(kTwoViewGeometriesBackupTable)) return 0;
  Statement stmt(db_, path_,
                 std::string("SELECT COUNT(*) FROM ") + kTwoViewGeometriesBackupTable);
  return stmt.Step() ? static_cast<size_t>(stmt.Int64(0)) : 0;
}

size_t Database::RestoreTwoViewGeometries() {
  CheckWritable("restore two_view_geometries");
  return RestoreFromBackup("two_view_geometries", kTwoViewGeometriesBackupTable);
}

void Database::BeginTransaction() { Exec("BEGIN TRANSACTION"); }
void Database::CommitTransaction() { Exec("COMMIT"); }
void Database::RollbackTransaction() { Exec("ROLLBACK"); }

}  // namespace colmap_lidar
