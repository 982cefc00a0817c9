#include "stereo_rig/stations.h"

#include <ostream>

#include <algorithm>
#include <filesystem>
#include <set>
#include <sstream>
#include <stdexcept>

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;

constexpr const char* kScanExtensions[] = {".pcd", ".ply", ".bin"};

// Index in rig.cameras of the left (reference) and of the right camera.
struct StereoCameraIndices {
  size_t left = 0;
  size_t right = 1;
};

StereoCameraIndices StereoCameras(const RigConfig& rig) {
  if (rig.cameras.size() != 2) {
    throw std::invalid_argument(
        "a stereo station needs a rig config with exactly 2 cameras (left = reference, "
        "right), this one has " +
        std::to_string(rig.cameras.size()));
  }
  if (rig.cameras[0].ref_sensor == rig.cameras[1].ref_sensor) {
    throw std::invalid_argument(
        "a stereo station needs exactly one of the rig's 2 cameras to be the reference "
        "(\"ref_sensor\": true), the left camera");
  }
  StereoCameraIndices indices;
  if (!rig.cameras[0].ref_sensor) std::swap(indices.left, indices.right);
  return indices;
}

// "left/000012.png" with prefix "left/" -> "000012"; "" if nothing is left.
std::string StationName(const std::string& image_name, const std::string& prefix) {
  return fs::path(image_name.substr(prefix.size())).replace_extension().generic_string();
}

std::string QuotedPrefixes(const RigConfig& rig) {
  std::string list;
  for (const RigCameraConfig& camera : rig.cameras) {
    if (!list.empty()) list += ", ";
    list += "'" + camera.image_prefix + "'";
  }
  return list;
}

std::string JoinParams(const std::vector<double>& params) {
  std::ostringstream out;
  out.precision(17);
  out << "[";
  for (size_t i = 0; i < params.size(); ++i) out << (i > 0 ? ", " : "") << params[i];
  out << "]";
  return out.str();
}

}  // namespace

void LogStationWarnings(const StationSet& stations, const std::string& rig_config_path,
                        std::ostream& log) {
  for (const std::string& warning : stations.warnings) log << "warning: " << warning << "\n";
  if (!stations.unmatched_images.empty()) {
    log << "warning: " << stations.unmatched_images.size() << " images match no camera of "
        << rig_config_path << " (e.g. " << stations.unmatched_images.front()
        << "); they are not used\n";
  }
}

std::string FindLidarScan(const std::string& lidar_path, const std::string& station) {
  for (const char* extension : kScanExtensions) {
    const fs::path candidate = fs::path(lidar_path) / (station + extension);
    std::error_code ec;
    if (fs::is_regular_file(candidate, ec)) return candidate.string();
  }
  return "";
}

StationSet GroupImagesIntoStations(const std::vector<DatabaseImage>& images, const RigConfig& rig,
                                   const std::string& lidar_path) {
  const StereoCameraIndices stereo = StereoCameras(rig);
  if (!lidar_path.empty() && !fs::is_directory(lidar_path)) {
    throw std::runtime_error(lidar_path + ": not a folder (the LiDAR scans' folder)");
  }

  // Station name -> its images, and the name of each image taken, for the
  // message on a second image of the same camera and station.
  std::map<std::string, Station> by_name;
  std::map<uint32_t, std::string> image_names;
  StationSet result;
  for (const DatabaseImage& image : images) {
    const int index = rig.CameraIndexForImage(image.name);
    if (index < 0) {
      result.unmatched_images.push_back(image.name);
      continue;
    }
    const std::string& prefix = rig.cameras[static_cast<size_t>(index)].image_prefix;
    const std::string name = StationName(image.name, prefix);
    if (name.empty()) {
      throw std::runtime_error("image '" + image.name + "' is named by the rig's prefix '" +
                               prefix + "' alone; it names no station");
    }
    Station& station = by_name[name];
    station.name = name;
    std::optional<uint32_t>& slot =
        static_cast<size_t>(index) == stereo.left ? station.left_image_id : station.right_image_id;
    if (slot) {
      throw std::runtime_error("images '" + image_names.at(*slot) + "' and '" + image.name +
                               "' are both camera '" + prefix + "' of station " + name);
    }
    slot = image.image_id;
    image_names[image.image_id] = image.name;
  }
  if (by_name.empty()) {
    throw std::runtime_error("no database image starts with an image_prefix of the rig config (" +
                             QuotedPrefixes(rig) + "); " +
                             (images.empty() ? std::string("the database holds no images")
                                             : "e.g. '" + images.front().name + "'"));
  }

  const std::string& left_prefix = rig.cameras[stereo.left].image_prefix;
  const std::string& right_prefix = rig.cameras[stereo.right].image_prefix;
  for (auto& [name, station] : by_name) {
    const std::string where = "station " + name + ": ";
    if (!station.left_image_id) {
      result.warnings.push_back(where + "no left image (" + left_prefix + name +
                                ".*); only its right image takes part");
    }
    if (!station.right_image_id) {
      result.warnings.push_back(where + "no right image (" + right_prefix + name +
                                ".*); only its left image takes part, without stereo");
    }
    if (!lidar_path.empty()) {
      station.lidar_path = FindLidarScan(lidar_path, name);
      if (station.lidar_path.empty()) {
        result.warnings.push_back(where + "no LiDAR scan in " + lidar_path +
                                  " (.pcd, .ply or .bin); it takes no part in the LiDAR "
                                  "checks");
      }
    }
    const int station_index = static_cast<int>(result.stations.size());
    if (station.left_image_id) {
      result.station_of_image[*station.left_image_id] = {station_index, kLeftCamera};
    }
    if (station.right_image_id) {
      result.station_of_image[*station.right_image_id] = {station_index, kRightCamera};
    }
    result.stations.push_back(std::move(station));
  }
  return result;
}

std::vector<IntrinsicsMismatch> CheckRigIntrinsicsAgainstDatabase(
    const std::vector<Camera>& cameras, const std::vector<DatabaseImage>& images,
    const RigConfig& rig) {
  std::map<uint32_t, const Camera*> camera_by_id;
  for (const Camera& camera : cameras) camera_by_id[camera.camera_id] = &camera;
  // Database camera -> the rig cameras whose images use it.
  std::map<uint32_t, std::set<int>> rig_cameras_of;
  for (const DatabaseImage& image : images) {
    const int index = rig.CameraIndexForImage(image.name);
    if (index < 0) continue;
    if (camera_by_id.count(image.camera_id) == 0) {
      throw std::runtime_error("image '" + image.name + "' refers to camera " +
                               std::to_string(image.camera_id) +
                               ", which the database does not hold");
    }
    rig_cameras_of[image.camera_id].insert(index);
  }

  std::vector<IntrinsicsMismatch> mismatches;
  for (const auto& [camera_id, rig_indices] : rig_cameras_of) {
    const Camera& camera = *camera_by_id.at(camera_id);
    for (const int index : rig_indices) {
      const RigCameraConfig& config = rig.cameras[static_cast<size_t>(index)];
      if (!config.camera_model_id || config.camera_params.empty()) continue;
      if (camera.model_id == *config.camera_model_id && camera.params == config.camera_params) {
        continue;
      }
      std::string description = "database camera " + std::to_string(camera_id) + " (images " +
                                config.image_prefix + "...): " + camera.ModelName() + " " +
                                JoinParams(camera.params) +
                                ", rig config: " + CameraModelIdToName(*config.camera_model_id) +
                                " " + JoinParams(config.camera_params);
      if (rig_indices.size() > 1) {
        description += "; the camera is shared by the images of " +
                       std::to_string(rig_indices.size()) +
                       " rig cameras, each needs a camera of its own";
      }
      mismatches.push_back({camera_id, index, std::move(description)});
    }
  }
  return mismatches;
}

}  // namespace colmap_lidar
