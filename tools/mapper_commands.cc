#include "tools/mapper_commands.h"

#include <exception>
#include <ostream>

namespace colmap_lidar {

nlohmann::json DatabaseSummaryToJson(const DatabaseSummary& s) {
  nlohmann::json by_config = nlohmann::json::object();
  for (const auto& [name, count] : s.verified_pairs_by_config) {
    by_config[name] = count;
  }
  return {
      {"database_user_version", s.user_version},
      {"num_cameras", s.num_cameras},
      {"num_images", s.num_images},
      {"num_keypoints", s.num_keypoints},
      {"num_matched_pairs", s.num_matched_pairs},
      {"num_matches", s.num_matches},
      {"num_verified_pairs", s.num_verified_pairs},
      {"verified_pairs_by_config", by_config},
      {"num_inlier_matches", s.num_inlier_matches},
  };
}

int RunDatabaseInfo(const std::string& database_path, std::ostream& out,
                    std::ostream& err) {
  try {
    const Database database = Database::Open(database_path, Database::Mode::kReadOnly);
    out << DatabaseSummaryToJson(database.Summary()).dump(2) << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

int RunRestoreTwoViewGeometries(const std::string& database_path,
                                std::ostream& out, std::ostream& err) {
  try {
    Database database = Database::Open(database_path, Database::Mode::kReadWrite);
    const size_t restored = database.RestoreTwoViewGeometries();
    if (restored == 0) {
      out << database_path << ": no saved two_view_geometries rows; nothing to restore\n";
    } else {
      out << database_path << ": restored " << restored
          << " two_view_geometries rows and removed table "
          << Database::kTwoViewGeometriesBackupTable << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace colmap_lidar
