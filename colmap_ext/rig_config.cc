#include "colmap_ext/rig_config.h"


#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

namespace colmap_lidar {
namespace {

using nlohmann::json;

std::vector<double> ReadNumbers(const json& object, const char* key, size_t size,
                                const std::string& where) {
  const json& value = object.at(key);
  if (!value.is_array() || value.size() != size) {
    throw std::runtime_error(where + ": '" + key + "' must be a list of " +
                             std::to_string(size) + " numbers");
  }
  std::vector<double> numbers;
  for (const json& v : value) {
    if (!v.is_number() || !std::isfinite(v.get<double>())) {
      throw std::runtime_error(where + ": '" + key + "' holds a non-number");
    }
    numbers.push_back(v.get<double>());
  }
  return numbers;
}

constexpr double kUnitQuaternionTolerance = 0.01;
// A stereo pair closer than this has no usable depth.
constexpr double kMinBaselineM = 1e-3;

// Pose from a "<name>_rotation" [qw, qx, qy, qz] and "<name>_translation".
Rigid3d ReadPose(const json& object, const std::string& name,
                 const std::string& where) {
  const std::string rot_key = name + "_rotation", trans_key = name + "_translation";
  Vector7d params;
  params.head<4>() << 1, 0, 0, 0;
  params.tail<3>().setZero();
  if (object.contains(rot_key)) {
    const auto q = ReadNumbers(object, rot_key.c_str(), 4, where);
    params.head<4>() << q[0], q[1], q[2], q[3];
    // Rounded unit quaternions pass (0.7071 ...); a near-zero or scaled one
    // is a mistake that normalising would hide.
    const double norm = params.head<4>().norm();
    if (!(std::abs(norm - 1) <= kUnitQuaternionTolerance)) {
      throw std::runtime_error(where + ": '" + rot_key + "' is not a unit quaternion (norm " +
                               std::to_string(norm) + ")");
    }
  }
  if (object.contains(trans_key)) {
    const auto t = ReadNumbers(object, trans_key.c_str(), 3, where);
    params.tail<3>() << t[0], t[1], t[2];
  }
  try {
    return Rigid3d::FromParams(params);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(where + ": " + name + ": " + e.what());
  }
}

json PoseJson(const Rigid3d& pose, const std::string& name, json object) {
  const Vector7d p = pose.ToParams();
  object[name + "_rotation"] = {p[0], p[1], p[2], p[3]};
  object[name + "_translation"] = {p[4], p[5], p[6]};
  return object;
}

// The "lidar" object's optional uncertainty of the extrinsic: sigma or
// covariance (not both), checked.
void ReadLidarUncertainty(const json& lidar, const std::string& where, RigConfig* config) {
  if (lidar.contains("lidar_from_rig_sigma") && lidar.contains("lidar_from_rig_covariance")) {
    throw std::runtime_error(where + ": give 'lidar_from_rig_sigma' or "
                             "'lidar_from_rig_covariance', not both");
  }
  if (lidar.contains("lidar_from_rig_sigma")) {
    const std::vector<double> sigma = ReadNumbers(lidar, "lidar_from_rig_sigma", 2, where);
    if (!(sigma[0] > 0 && sigma[1] > 0)) {
      throw std::runtime_error(where + ": 'lidar_from_rig_sigma' [rotation_deg, "
                               "translation_m] must be positive");
    }
    config->lidar_from_rig_sigma = std::array<double, 2>{sigma[0], sigma[1]};
  }
  if (lidar.contains("lidar_from_rig_covariance")) {
    const std::vector<double> c = ReadNumbers(lidar, "lidar_from_rig_covariance", 36, where);
    Eigen::Matrix<double, 6, 6> m;
    for (int i = 0; i < 36; ++i) m(i / 6, i % 6) = c[static_cast<size_t>(i)];
    if (!IsSymmetricPositiveDefinite(m)) {
      throw std::runtime_error(where + ": 'lidar_from_rig_covariance' must be a symmetric "
                               "positive definite 6x6 matrix (36 numbers, row-major)");
    }
    std::array<double, 36> covariance;
    std::copy(c.begin(), c.end(), covariance.begin());
    config->lidar_from_rig_covariance = covariance;
  }
}

}  // namespace

const RigCameraConfig& RigConfig::RefCamera() const {
  for (const RigCameraConfig& camera : cameras) {
    if (camera.ref_sensor) return camera;
  }
  throw std::runtime_error("rig config has no camera with \"ref_sensor\": true");
}

int RigConfig::CameraIndexForImage(const std::string& image_name) const {
  for (size_t i = 0; i < cameras.size(); ++i) {
    if (image_name.rfind(cameras[i].image_prefix, 0) == 0) return static_cast<int>(i);
  }
  return -1;
}

RigConfig ParseRigConfig(const std::string& json_text, const std::string& source) {
  json root;
  try {
    root = json::parse(json_text);
  } catch (const json::exception& e) {  // parse_error, or out_of_range for a number overflow
    throw std::runtime_error(source + ": not valid JSON: " + e.what());
  }
  if (!root.is_array() || root.size() != 1) {
    throw std::runtime_error(source + ": a rig config is a list holding exactly one "
                             "rig (the stereo station)");
  }
  const json& rig = root[0];
  if (!rig.is_object() || !rig.contains("cameras") || !rig["cameras"].is_array()) {
    throw std::runtime_error(source + ": the rig has no list 'cameras'");
  }
  RigConfig config;
  int num_ref = 0;
  try {
    for (size_t i = 0; i < rig["cameras"].size(); ++i) {
      const json& cam = rig["cameras"][i];
      const std::string where = source + ": cameras[" + std::to_string(i) + "]";
      if (!cam.is_object() || !cam.contains("image_prefix") ||
          !cam["image_prefix"].is_string()) {
        throw std::runtime_error(where + ": 'image_prefix' (a string) is missing");
      }
      RigCameraConfig camera;
      camera.image_prefix = cam["image_prefix"].get<std::string>();
      if (camera.image_prefix.empty()) {
        throw std::runtime_error(where + ": 'image_prefix' is empty");
      }
      camera.ref_sensor = cam.value("ref_sensor", false);
      num_ref += camera.ref_sensor ? 1 : 0;
      camera.cam_from_rig = ReadPose(cam, "cam_from_rig", where);
      if (cam.contains("camera_model_name")) {
        try {
          camera.camera_model_id =
              CameraModelNameToId(cam["camera_model_name"].get<std::string>());
        } catch (const std::exception& e) {
          throw std::runtime_error(where + ": " + e.what());
        }
        if (cam.contains("camera_params")) {
          camera.camera_params = ReadNumbers(
              cam, "camera_params",
              static_cast<size_t>(CameraModelNumParams(*camera.camera_model_id)), where);
          for (int f = 0; f < CameraModelNumFocalLengths(*camera.camera_model_id); ++f) {
            if (!(camera.camera_params[static_cast<size_t>(f)] > 0)) {
              throw std::runtime_error(where + ": 'camera_params' holds a focal length of " +
                                       std::to_string(camera.camera_params[static_cast<size_t>(f)]) +
                                       " (it must be positive)");
            }
          }
        }
      }
      config.cameras.push_back(std::move(camera));
    }
    if (rig.contains("lidar")) {
      // Both parts of the extrinsic, given: a missing one is no identity.
      const json& lidar = rig["lidar"];
      if (!lidar.is_object() || !lidar.contains("lidar_from_rig_rotation") ||
          !lidar.contains("lidar_from_rig_translation")) {
        throw std::runtime_error(source + ": lidar: an object with 'lidar_from_rig_rotation' "
                                 "[qw, qx, qy, qz] and 'lidar_from_rig_translation' [x, y, z] "
                                 "is needed, got " + lidar.dump());
      }
      config.lidar_from_rig = ReadPose(lidar, "lidar_from_rig", source + ": lidar");
      ReadLidarUncertainty(lidar, source + ": lidar", &config);
    }
  } catch (const json::exception& e) {
    throw std::runtime_error(source + ": " + e.what());
  }
  if (num_ref != 1) {
    throw std::runtime_error(source + ": exactly one camera must have "
                             "\"ref_sensor\": true, found " + std::to_string(num_ref));
  }
  for (size_t i = 0; i < config.cameras.size(); ++i) {
    for (size_t j = 0; j < config.cameras.size(); ++j) {
      if (i != j && config.cameras[j].image_prefix.rfind(config.cameras[i].image_prefix, 0) == 0) {
        throw std::runtime_error(source + ": image_prefix '" +
                                 config.cameras[i].image_prefix + "' is a prefix of '" +
                                 config.cameras[j].image_prefix + "'; images would be ambiguous");
      }
    }
  }
  for (size_t i = 0; i < config.cameras.size(); ++i) {
    const RigCameraConfig& camera = config.cameras[i];
    const double baseline = camera.cam_from_rig.Inverse().translation.norm();
    if (!camera.ref_sensor && !(baseline >= kMinBaselineM)) {
      throw std::runtime_error(source + ": cameras[" + std::to_string(i) + "] ('" +
                               camera.image_prefix + "') is " + std::to_string(baseline) +
                               " m from the reference camera (cam_from_rig_translation " +
                               "missing or zero?): a stereo baseline of at least 1 mm is needed");
    }
  }
  return config;
}

RigConfig ReadRigConfig(const std::string& path) {
  std::error_code error;
  if (std::filesystem::is_directory(path, error)) {
    throw std::runtime_error(path + ": is a folder; the rig config is a file (rig.json)");
  }
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open rig config");
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseRigConfig(ss.str(), path);
}

void WriteRigConfig(const RigConfig& config, const std::string& path) {
  json cameras = json::array();
  for (const RigCameraConfig& camera : config.cameras) {
    json cam = {{"image_prefix", camera.image_prefix}};
    if (camera.ref_sensor) {
      cam["ref_sensor"] = true;
    } else {
      cam = PoseJson(camera.cam_from_rig, "cam_from_rig", cam);
    }
    if (camera.camera_model_id) {
      cam["camera_model_name"] = CameraModelIdToName(*camera.camera_model_id);
      if (!camera.camera_params.empty()) cam["camera_params"] = camera.camera_params;
    }
    cameras.push_back(cam);
  }
  json rig = {{"cameras", cameras}};
  if (config.lidar_from_rig) {
    rig["lidar"] = PoseJson(*config.lidar_from_rig, "lidar_from_rig", json::object());
    if (config.lidar_from_rig_sigma) rig["lidar"]["lidar_from_rig_sigma"] = *config.lidar_from_rig_sigma;
    if (config.lidar_from_rig_covariance) {
      rig["lidar"]["lidar_from_rig_covariance"] = *config.lidar_from_rig_covariance;
    }
  }
  std::ofstream out(path);
  out << json::array({rig}).dump(2) << "\n";
  out.close();
  if (!out) throw std::runtime_error(path + ": cannot write rig config");
}

}  // namespace colmap_lidar
