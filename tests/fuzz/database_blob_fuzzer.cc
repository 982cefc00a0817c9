// Fuzz target: the database's row and blob decoding. A COLMAP 3.8 database
// with two images is made once; each input writes one row (keypoints,
// descriptors, matches, two_view_geometries or a camera) with fuzzed rows,
// cols, integers and blobs through SQLite directly, then reads every table
// back through Database. Input: byte 0 picks the table; int64 rows, int64
// cols, int32 aux (config, camera model or the second image id) follow; then
// the blobs, each led by a uint16 length (the last takes what is left).
#include <sqlite3.h>

#include "colmap_ext/database.h"
#include "tests/fuzz/fuzz_support.h"

namespace {

using namespace colmap_lidar;

struct Fixture {
  std::string path;
  sqlite3* raw = nullptr;
};

void Exec(sqlite3* db, const char* sql) {
  if (sqlite3_exec(db, sql, nullptr, nullptr, nullptr) != SQLITE_OK) std::abort();
}

Fixture& TheFixture() {
  static Fixture fixture = [] {
    Fixture f;
    f.path = fuzz::ScratchFolder() + "/database.db";
    std::remove(f.path.c_str());
    {
      Database db = Database::Create(f.path);
      Camera camera;
      camera.model_id = CameraModelId::kPinhole;
      camera.width = 640;
      camera.height = 480;
      camera.params = {500, 500, 320, 240};
      const uint32_t camera_id = db.WriteCamera(camera);
      for (const char* name : {"left/0.png", "right/0.png"}) {
        DatabaseImage image;
        image.name = name;
        image.camera_id = camera_id;
        db.WriteImage(image);
      }
    }
    if (sqlite3_open(f.path.c_str(), &f.raw) != SQLITE_OK) std::abort();
    Exec(f.raw, "PRAGMA synchronous = OFF");
    return f;
  }();
  return fixture;
}

void BindBlobOrNull(sqlite3_stmt* stmt, int i, const std::string& bytes, bool null_if_empty) {
  if (bytes.empty() && null_if_empty) {
    sqlite3_bind_null(stmt, i);
  } else {
    sqlite3_bind_blob64(stmt, i, bytes.data(), bytes.size(), SQLITE_TRANSIENT);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  Fixture& f = TheFixture();
  fuzz::InputCursor in(data, size);
  const uint8_t table = in.Take<uint8_t>() % 5;
  const int64_t rows = in.Take<int64_t>();
  const int64_t cols = in.Take<int64_t>();
  const int32_t aux = in.Take<int32_t>();
  auto blob = [&in] { return in.TakeBytes(in.Take<uint16_t>()); };

  Exec(f.raw, "DELETE FROM keypoints; DELETE FROM descriptors; DELETE FROM matches; "
              "DELETE FROM two_view_geometries; DELETE FROM cameras WHERE camera_id > 1;");
  sqlite3_stmt* stmt = nullptr;
  const uint64_t pair_id = ImagePairToPairId(1, 2);
  switch (table) {
    case 0:
    case 1:
      sqlite3_prepare_v2(f.raw,
                         table == 0 ? "INSERT INTO keypoints VALUES (?, ?, ?, ?)"
                                    : "INSERT INTO descriptors VALUES (?, ?, ?, ?)",
                         -1, &stmt, nullptr);
      sqlite3_bind_int64(stmt, 1, 1 + (aux & 1));
      break;
    case 2:
      sqlite3_prepare_v2(f.raw, "INSERT INTO matches VALUES (?, ?, ?, ?)", -1, &stmt, nullptr);
      sqlite3_bind_int64(stmt, 1, static_cast<int64_t>(pair_id));
      break;
    case 3:
      sqlite3_prepare_v2(f.raw,
                         "INSERT INTO two_view_geometries VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                         -1, &stmt, nullptr);
      sqlite3_bind_int64(stmt, 1, static_cast<int64_t>(pair_id));
      sqlite3_bind_int(stmt, 5, aux);
      for (int col = 6; col <= 10; ++col) BindBlobOrNull(stmt, col, blob(), true);
      break;
    case 4:
      sqlite3_prepare_v2(f.raw, "INSERT INTO cameras VALUES (2, ?, ?, ?, ?, 0)", -1, &stmt,
                         nullptr);
      sqlite3_bind_int(stmt, 1, aux);
      sqlite3_bind_int64(stmt, 2, rows);
      sqlite3_bind_int64(stmt, 3, cols);
      BindBlobOrNull(stmt, 4, in.TakeBytes(in.size()), true);
      break;
  }
  if (table != 4) {
    sqlite3_bind_int64(stmt, 2, rows);
    sqlite3_bind_int64(stmt, 3, cols);
    BindBlobOrNull(stmt, 4, in.TakeBytes(in.size()), (aux & 2) != 0);
  }
  if (sqlite3_step(stmt) != SQLITE_DONE) std::abort();
  sqlite3_finalize(stmt);

  fuzz::ExpectNamedErrorOnly(f.path, [&] {
    const Database db = Database::Open(f.path);
    db.Summary();
    db.ReadAllCameras();
    db.ReadAllImages();
    for (uint32_t image_id : {1u, 2u}) {
      db.ReadKeypoints(image_id);
      db.ReadDescriptors(image_id);
    }
    db.ReadMatches(1, 2);
    db.ReadAllMatches();
    db.ReadTwoViewGeometry(1, 2);
    db.ReadAllTwoViewGeometries();
  });
  return 0;
}
