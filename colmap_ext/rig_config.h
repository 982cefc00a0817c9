// rig.json: COLMAP's rig config (a list of rigs, cameras by image_prefix, the
// reference camera with "ref_sensor": true, the others with
// cam_from_rig_rotation [qw, qx, qy, qz] and cam_from_rig_translation
// [x, y, z] in metres, each camera with optional camera_model_name and
// camera_params), extended by a "lidar" object in the rig:
//   "lidar": {"lidar_from_rig_rotation": [qw, qx, qy, qz],
//             "lidar_from_rig_translation": [x, y, z],
//             "lidar_from_rig_sigma": [rotation_deg, translation_m]}
// The optional sigma is the calibration's uncertainty, per axis; or
// "lidar_from_rig_covariance": 36 numbers, the 6x6 covariance (row-major)
// of e = [rotation vector of R R_given^T (rad); t - t_given (m)], R and t
// those of lidar_from_rig (symmetric positive definite). Neither: the
// mapper's documented default (sfm/joint_bundle_adjustment.h).

// The rig frame is the reference (left) camera's frame.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "colmap_ext/camera_models.h"
#include "base/rigid3.h"

namespace colmap_lidar {

struct RigCameraConfig {
  std::string image_prefix;   // e.g. "left/"
  bool ref_sensor = false;
  Rigid3d cam_from_rig;       // identity for the reference camera
  // Intrinsics, where the config gives them (model name and params).
  std::optional<CameraModelId> camera_model_id;
  std::vector<double> camera_params;
};

struct RigConfig {
  std::vector<RigCameraConfig> cameras;
  std::optional<Rigid3d> lidar_from_rig;
  // How well the extrinsic is known (at most one of them; see above).
  std::optional<std::array<double, 2>> lidar_from_rig_sigma;  // rotation deg, translation m
  std::optional<std::array<double, 36>> lidar_from_rig_covariance;

  // The reference camera; throws std::runtime_error if there is none.
  const RigCameraConfig& RefCamera() const;
  // Index of the camera whose prefix starts `image_name`, or -1.
  int CameraIndexForImage(const std::string& image_name) const;
};

// Reads a rig config file. Only single-rig files are accepted (a station is
// one rig). Throws std::runtime_error naming the file and the field that is
// missing or wrong.
RigConfig ReadRigConfig(const std::string& path);
RigConfig ParseRigConfig(const std::string& json_text, const std::string& source);
// Writes `config` as a one-rig list, in the format ReadRigConfig reads.
void WriteRigConfig(const RigConfig& config, const std::string& path);

}  // namespace colmap_lidar
