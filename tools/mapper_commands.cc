#include "tools/mapper_commands.h"

#include <exception>
#include <map>
#include <ostream>

namespace colmap_lidar {

nlohmann::ordered_json DatabaseSummaryToJson(const DatabaseSummary& s) {
  nlohmann::ordered_json by_config = nlohmann::ordered_json::object();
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

nlohmann::ordered_json SparseModelSummaryToJson(const SparseModel& model) {
  size_t num_points2D = 0;
  for (const auto& [id, image] : model.images) num_points2D += image.points2D.size();
  const size_t num_observations = model.NumObservations();
  double error_sum = 0;
  size_t num_with_error = 0;
  for (const auto& [id, point] : model.points3D) {
    if (point.error >= 0) {
      error_sum += point.error;
      ++num_with_error;
    }
  }
  auto mean = [](double sum, size_t n) { return n == 0 ? 0.0 : sum / static_cast<double>(n); };
  return {
      {"num_cameras", model.cameras.size()},
      {"num_images", model.images.size()},
      {"num_points2D", num_points2D},
      {"num_points3D", model.points3D.size()},
      {"num_observations", num_observations},
      {"mean_track_length", mean(static_cast<double>(num_observations), model.points3D.size())},
      {"mean_observations_per_image",
       mean(static_cast<double>(num_observations), model.images.size())},
      {"mean_reprojection_error_px", mean(error_sum, num_with_error)},
      {"num_rigs", model.rigs.size()},
      {"num_frames", model.frames.size()},
  };
}

int RunModelInfo(const std::string& model_path, std::ostream& out, std::ostream& err) {
  try {
    const SparseModel model = ReadSparseModel(model_path);
    model.CheckConsistency();
    out << SparseModelSummaryToJson(model).dump(2) << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

int RunDatabaseInfo(const std::string& database_path, std::ostream& out,
                    std::ostream& err) {
  try {
    const Database database = Database::Open(database_path, Database::Mode::kReadOnly);
    database.ReadAllCameras();  // validates models and parameter blobs
    out << DatabaseSummaryToJson(database.Summary()).dump(2) << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

int RunExtractAndMatch(const std::string& dataset_path, const std::string& database_path,
                       const ColmapMatchingOptions& options, std::ostream& out,
                       std::ostream& err) {
  try {
    RunColmapMatching(dataset_path, database_path, options, &err);
    const Database database = Database::Open(database_path, Database::Mode::kReadOnly);
    out << DatabaseSummaryToJson(database.Summary()).dump(2) << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

int RunRelativeMotions(const std::string& database_path, const std::string& rig_config_path,
                       const std::string& output_path, const RelativeMotionsOptions& options,
                       std::ostream& out, std::ostream& err) {
  try {
    std::string error;
    if (!options.Check(&error)) {
      err << "error: " << error << "\n";
      return 2;
    }
    const RigConfig rig = ReadRigConfig(rig_config_path);
    const Database db = Database::Open(database_path, Database::Mode::kReadOnly);
    const StationSet stations = GroupImagesIntoStations(db.ReadAllImages(), rig, "");
    for (const std::string& warning : stations.warnings) err << "warning: " << warning << "\n";
    if (!stations.unmatched_images.empty()) {
      err << "warning: " << stations.unmatched_images.size()
          << " images match no camera of " << rig_config_path << " (e.g. "
          << stations.unmatched_images.front() << "); they are not used\n";
    }
    const StereoRig stereo = StereoRigFromConfig(rig, db, stations);
    const RelativeMotionsResult result = SolveRelativeMotions(db, stations, stereo, options, &err);
    WriteRelativeMotionsCsv(output_path, stations, result.solved);
    std::map<std::string, int> by_type;
    for (const StationPairMotion& m : result.solved) ++by_type[ViewTypeName(m.motion.view_type)];
    out << "solved " << result.solved.size() << " of " << result.num_candidates
        << " candidate station pairs (";
    bool first = true;
    for (const auto& [type, count] : by_type) {
      out << (first ? "" : ", ") << type << " " << count;
      first = false;
    }
    out << "); " << result.failed.size() << " failed; table: " << output_path << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

int RunApplyRig(const std::string& database_path, const std::string& rig_config_path,
                std::ostream& out, std::ostream& err) {
  try {
    const RigConfig rig = ReadRigConfig(rig_config_path);
    Database db = Database::Open(database_path, Database::Mode::kReadWrite);
    const std::vector<Camera> cameras = db.ReadAllCameras();
    const std::vector<IntrinsicsMismatch> mismatches =
        CheckRigIntrinsicsAgainstDatabase(cameras, db.ReadAllImages(), rig);
    std::vector<Camera> updated;
    for (const IntrinsicsMismatch& m : mismatches) {
      const RigCameraConfig& config = rig.cameras[static_cast<size_t>(m.rig_camera_index)];
      for (Camera camera : cameras) {
        if (camera.camera_id != m.camera_id) continue;
        camera.model_id = *config.camera_model_id;
        camera.params = config.camera_params;
        camera.has_prior_focal_length = true;
        updated.push_back(camera);
        out << "camera " << camera.camera_id << ": " << m.description << "\n";
      }
    }
    db.UpdateCamerasWithBackup(updated);
    out << database_path << ": " << updated.size()
        << " cameras set to the rig's intrinsics (originals kept; restore_database undoes it)\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

int RunRestoreDatabase(const std::string& database_path, std::ostream& out, std::ostream& err) {
  try {
    Database database = Database::Open(database_path, Database::Mode::kReadWrite);
    const size_t geometries = database.RestoreTwoViewGeometries();
    const size_t cameras = database.RestoreCameras();
    out << database_path << ": restored " << geometries << " two_view_geometries rows and "
        << cameras << " cameras rows\n";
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
