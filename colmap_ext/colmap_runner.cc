#include "colmap_ext/colmap_runner.h"

#include <cstdlib>
#include <filesystem>
#include <ostream>
#include <sstream>
#include <stdexcept>

#include "colmap_ext/database.h"
#include "colmap_ext/rig_config.h"

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;

std::string Quote(const std::string& s) {
  std::string quoted = "'";
  for (char c : s) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

void Run(const std::string& command, const std::string& log_path, const std::string& what) {
  const std::string full = "QT_QPA_PLATFORM=offscreen " + command + " > " + Quote(log_path) +
                           " 2>&1 < /dev/null";
  const int status = std::system(full.c_str());
  if (status != 0) {
    throw std::runtime_error("colmap " + what + " failed (status " + std::to_string(status) +
                             "); see " + log_path);
  }
}

std::string JoinParams(const std::vector<double>& params) {
  std::ostringstream ss;
  ss.precision(17);
  for (size_t i = 0; i < params.size(); ++i) ss << (i ? "," : "") << params[i];
  return ss.str();
}

void CheckOptions(const ColmapMatchingOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
}

void CheckDatabaseExists(const std::string& database_path) {
  if (!fs::is_regular_file(database_path)) {
    throw std::runtime_error(database_path + ": no such database (extract features first)");
  }
}

// CPU matching with the options' threads.
std::string SiftMatchingArguments(const ColmapMatchingOptions& options) {
  return " --SiftMatching.use_gpu 0 --SiftMatching.num_threads " +
         std::to_string(options.num_threads);
}

}  // namespace

bool ColmapMatchingOptions::Check(std::string* error) const {
  if (colmap_path.empty()) {
    if (error) *error = "colmap_path is empty";
    return false;
  }
  if (max_num_features < 100) {
    if (error) *error = "max_num_features must be at least 100";
    return false;
  }
  if (num_threads == 0 || num_threads < -1) {
    if (error) *error = "num_threads must be -1 (all cores) or positive";
    return false;
  }
  return true;
}

void RequireNoDatabase(const std::string& database_path) {
  if (fs::exists(database_path)) {
    throw std::runtime_error(database_path + ": exists; colmap-lidar does not add to an "
                             "existing database (remove it or choose another path)");
  }
}

void RunColmapFeatureExtraction(const std::string& dataset_path,
                                const std::string& database_path,
                                const ColmapMatchingOptions& options, std::ostream* log) {
  CheckOptions(options);
  const fs::path dataset(dataset_path);
  const RigConfig rig = ReadRigConfig((dataset / "rig.json").string());
  const fs::path images = dataset / "images";
  if (!fs::is_directory(images)) {
    throw std::runtime_error(images.string() + ": no images folder in the dataset");
  }
  RequireNoDatabase(database_path);
  const RigCameraConfig& ref = rig.RefCamera();
  std::string intrinsics;
  if (ref.camera_model_id && !ref.camera_params.empty()) {
    intrinsics = " --ImageReader.camera_model " + CameraModelIdToName(*ref.camera_model_id) +
                 " --ImageReader.camera_params " + JoinParams(ref.camera_params);
  }
  const std::string threads = std::to_string(options.num_threads);
  if (log) *log << "[colmap] feature_extractor on " << images.string() << "\n";
  Run(Quote(options.colmap_path) + " feature_extractor --database_path " + Quote(database_path) +
          " --image_path " + Quote(images.string()) +
          " --ImageReader.single_camera_per_folder 1" + intrinsics +
          " --SiftExtraction.use_gpu 0 --SiftExtraction.num_threads " + threads +
          " --SiftExtraction.max_num_features " + std::to_string(options.max_num_features),
      database_path + ".feature_extractor.log", "feature_extractor");

  // COLMAP gave every folder the reference camera's intrinsics; put each
  // rig camera's own where the config gives them.
  {
    Database db = Database::Open(database_path, Database::Mode::kReadWrite);
    std::map<uint32_t, Camera> cameras;
    for (const Camera& camera : db.ReadAllCameras()) cameras[camera.camera_id] = camera;
    std::map<uint32_t, int> rig_camera_of;
    for (const DatabaseImage& image : db.ReadAllImages()) {
      const int index = rig.CameraIndexForImage(image.name);
      if (index >= 0) rig_camera_of[image.camera_id] = index;
    }
    for (const auto& [camera_id, index] : rig_camera_of) {
      const RigCameraConfig& config = rig.cameras[static_cast<size_t>(index)];
      if (!config.camera_model_id || config.camera_params.empty()) continue;
      Camera camera = cameras.at(camera_id);
      if (camera.model_id == *config.camera_model_id && camera.params == config.camera_params) {
        continue;
      }
      camera.model_id = *config.camera_model_id;
      camera.params = config.camera_params;
      camera.has_prior_focal_length = true;
      db.UpdateCamera(camera);
      if (log) *log << "[colmap] camera " << camera_id << " (" << config.image_prefix
                    << ") set to the rig's " << camera.ModelName() << " intrinsics\n";
    }
  }
}

void RunColmapExhaustiveMatching(const std::string& database_path,
                                 const ColmapMatchingOptions& options, std::ostream* log) {
  CheckOptions(options);
  CheckDatabaseExists(database_path);
  if (log) *log << "[colmap] exhaustive_matcher\n";
  Run(Quote(options.colmap_path) + " exhaustive_matcher --database_path " +
          Quote(database_path) + SiftMatchingArguments(options),
      database_path + ".exhaustive_matcher.log", "exhaustive_matcher");
}

void RunColmapMatchesImporter(const std::string& database_path,
                              const std::string& match_list_path,
                              const ColmapMatchingOptions& options, std::ostream* log) {
  CheckOptions(options);
  CheckDatabaseExists(database_path);
  if (!fs::is_regular_file(match_list_path)) {
    throw std::runtime_error(match_list_path + ": no such match list");
  }
  if (log) *log << "[colmap] matches_importer on the pairs of " << match_list_path << "\n";
  Run(Quote(options.colmap_path) + " matches_importer --database_path " + Quote(database_path) +
          " --match_list_path " + Quote(match_list_path) + " --match_type pairs" +
          SiftMatchingArguments(options),
      database_path + ".matches_importer.log", "matches_importer");
}

}  // namespace colmap_lidar
