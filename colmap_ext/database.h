// COLMAP's SQLite database, as written by COLMAP 3.8 and read by every later
// version.
//
// - Reads cameras, images, keypoints, matches and two-view geometries.
//   Tolerates the extra tables and NULL blobs of later versions (3.10
//   `pose_priors`; 3.12 `rigs`, `rig_sensors`, `frames`, `frame_data`; 4.0
//   nullable F/E/H/qvec/tvec and `descriptors.type`).
// - `pair_id = 2147483647 * min(id1, id2) + max(id1, id2)`; the smaller image
//   id is "image 1" of a pair and stored match columns follow that order.
//   ReadMatches / ReadTwoViewGeometry take the ids in the caller's order and
//   swap the columns when needed, as COLMAP does.
// - Updating `two_view_geometries` (or `cameras`) first saves each row it
//   changes, once, into the table `colmap_lidar_two_view_geometries_backup`
//   (`colmap_lidar_cameras_backup`), same columns, in the same transaction
//   as the update. RestoreTwoViewGeometries() (RestoreCameras()) puts the
//   saved rows back and drops the backup table (docs/DATABASE.md).
//
// Errors: DatabaseError (a std::runtime_error) whose message starts with the
// database path and names the table, the record and the problem.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "colmap_ext/camera_models.h"

struct sqlite3;

namespace colmap_lidar {

class DatabaseError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The largest number of images COLMAP's pair ids allow.
constexpr uint64_t kMaxNumImages = 2147483647;

uint64_t ImagePairToPairId(uint32_t image_id1, uint32_t image_id2);
// (smaller id, larger id).
std::pair<uint32_t, uint32_t> PairIdToImagePair(uint64_t pair_id);

// `two_view_geometries.config` values.
enum class TwoViewGeometryConfig : int {
  kUndefined = 0,
  kDegenerate = 1,
  kCalibrated = 2,
  kUncalibrated = 3,
  kPlanar = 4,
  kPanoramic = 5,
  kPlanarOrPanoramic = 6,
  kWatermark = 7,
  kMultiple = 8,
  kCalibratedRig = 9,  // COLMAP 3.13+
};
// "CALIBRATED", ...; "UNKNOWN_<n>" for a value no COLMAP version defines.
std::string TwoViewGeometryConfigName(int config);

struct DatabaseImage {
  uint32_t image_id = 0;
  std::string name;
  uint32_t camera_id = 0;
};

struct Keypoint {
  float x = 0;  // pixels; centre of the top-left pixel at (0.5, 0.5)
  float y = 0;
};

struct FeatureMatch {
  uint32_t point2D_idx1 = 0;
  uint32_t point2D_idx2 = 0;
  bool operator==(const FeatureMatch& o) const {
    return point2D_idx1 == o.point2D_idx1 && point2D_idx2 == o.point2D_idx2;
  }
};
using FeatureMatches = std::vector<FeatureMatch>;

struct TwoViewGeometry {
  int config = static_cast<int>(TwoViewGeometryConfig::kUndefined);
  FeatureMatches inlier_matches;
  // Absent where the blob is NULL (COLMAP 4.0) or empty.
  std::optional<Eigen::Matrix3d> F, E, H;
  std::optional<Eigen::Quaterniond> cam2_from_cam1_rotation;
  std::optional<Eigen::Vector3d> cam2_from_cam1_translation;
};

// One row of `two_view_geometries`, keyed by its pair id (image_id1 < image_id2).
struct TwoViewGeometryRow {
  uint64_t pair_id = 0;
  uint32_t image_id1 = 0;
  uint32_t image_id2 = 0;
  TwoViewGeometry geometry;
};

struct MatchesRow {
  uint64_t pair_id = 0;
  uint32_t image_id1 = 0;
  uint32_t image_id2 = 0;
  FeatureMatches matches;
};

// Summary numbers, as SQLite counts them.
struct DatabaseSummary {
  int user_version = 0;
  size_t num_cameras = 0;
  size_t num_images = 0;
  size_t num_keypoints = 0;           // SUM(keypoints.rows)
  size_t num_matched_pairs = 0;       // matches rows with rows > 0
  size_t num_matches = 0;             // SUM(matches.rows)
  size_t num_verified_pairs = 0;      // two_view_geometries rows with rows > 0
  size_t num_inlier_matches = 0;      // SUM(two_view_geometries.rows)
  std::map<std::string, size_t> verified_pairs_by_config;  // rows > 0 only
};

class Database {
 public:
  enum class Mode { kReadOnly, kReadWrite };

  // Opens an existing COLMAP database. Throws DatabaseError naming the path
  // if it does not exist, is not SQLite, or lacks one of COLMAP's tables.
  static Database Open(const std::string& path, Mode mode = Mode::kReadOnly);
  // Creates a new database with COLMAP 3.8's schema (user_version 3800).
  // Throws if the file exists.
  static Database Create(const std::string& path);

  Database(Database&&) noexcept;
  Database& operator=(Database&&) noexcept;
  ~Database();

  const std::string& path() const { return path_; }
  int UserVersion() const;
  bool HasTable(const std::string& table) const;

  DatabaseSummary Summary() const;

  std::vector<Camera> ReadAllCameras() const;
  std::vector<DatabaseImage> ReadAllImages() const;
  std::vector<Keypoint> ReadKeypoints(uint32_t image_id) const;
  // The image's feature descriptors, row-major rows x cols uint8 (COLMAP's
  // SIFT: 128 columns, one row per keypoint); empty rows (and cols 0) when
  // the image has none. Throws DatabaseError for a blob whose size does not
  // match its rows and cols.
  struct Descriptors {
    size_t rows = 0;
    size_t cols = 0;
    std::vector<uint8_t> data;
  };
  Descriptors ReadDescriptors(uint32_t image_id) const;
  // Matches of the pair, columns in the order (image_id1, image_id2) asked.
  // Empty if the pair has no row.
  FeatureMatches ReadMatches(uint32_t image_id1, uint32_t image_id2) const;
  std::vector<MatchesRow> ReadAllMatches() const;
  // Geometry of the pair as seen from (image_id1, image_id2): inlier columns
  // swapped and relative pose inverted when image_id1 > image_id2. nullopt
  // if the pair has no row.
  std::optional<TwoViewGeometry> ReadTwoViewGeometry(uint32_t image_id1,
                                                     uint32_t image_id2) const;
  std::vector<TwoViewGeometryRow> ReadAllTwoViewGeometries() const;

  // --- Writing (Mode::kReadWrite) ---
  // Inserts a camera; camera.camera_id == 0 lets SQLite choose. Returns the id.
  uint32_t WriteCamera(const Camera& camera);
  // Replaces model, size and params of an existing camera.
  void UpdateCamera(const Camera& camera);
  uint32_t WriteImage(const DatabaseImage& image);
  void WriteKeypoints(uint32_t image_id, const std::vector<Keypoint>& keypoints);
  void WriteDescriptors(uint32_t image_id,
                        const std::vector<std::array<uint8_t, 128>>& descriptors);
  void WriteMatches(uint32_t image_id1, uint32_t image_id2,
                    const FeatureMatches& matches);
  void WriteTwoViewGeometry(uint32_t image_id1, uint32_t image_id2,
                            const TwoViewGeometry& geometry);

  // Sets config and inlier matches of existing rows (matches in the order
  // of the row's pair: image_id1 < image_id2), keeping F/E/H/qvec/tvec.
  // Saves each original row in the backup table first, unless that pair is
  // already saved there; everything in one transaction. Throws if a pair
  // has no row (nothing is changed then).
  struct TwoViewGeometryUpdate {
    uint64_t pair_id = 0;
    int config = 0;
    FeatureMatches inlier_matches;
  };
  void UpdateTwoViewGeometries(const std::vector<TwoViewGeometryUpdate>& updates);
  // Number of rows saved in the backup table (0 if there is none).
  size_t NumBackedUpTwoViewGeometries() const;
  // Puts every saved row back and drops the backup table, in one
  // transaction. Returns the number of rows restored.
  size_t RestoreTwoViewGeometries();

  // Replaces model, size and params of existing cameras, saving each
  // original row first (once) in `colmap_lidar_cameras_backup`, all in one
  // transaction. Throws (changing nothing) if a camera does not exist.
  void UpdateCamerasWithBackup(const std::vector<Camera>& cameras);
  // Puts the saved camera rows back and drops their backup table; returns
  // the number of rows restored.
  size_t RestoreCameras();

  void BeginTransaction();
  void CommitTransaction();
  void RollbackTransaction();

  // Names of the backup tables.
  static const char* const kTwoViewGeometriesBackupTable;
  static const char* const kCamerasBackupTable;

 private:
  Database(std::string path, sqlite3* db, Mode mode);
  void Exec(const std::string& sql) const;
  // Saves the row of `table` whose `key_column` is `key` into `backup`
  // (created with the table's columns if missing) unless a row of that key
  // is saved already. Call inside a savepoint.
  void SaveOriginalRow(const std::string& table, const std::string& backup,
                       const std::string& key_column, int64_t key);
  // Puts every row of `backup` back into `table` and drops `backup`.
  size_t RestoreFromBackup(const std::string& table, const std::string& backup);
  void CheckWritable(const char* what) const;

  std::string path_;
  sqlite3* db_ = nullptr;
  Mode mode_ = Mode::kReadOnly;
};

}  // namespace colmap_lidar
