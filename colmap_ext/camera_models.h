// COLMAP camera models: ids, names, parameter layouts and the two mappings
// between image pixels and normalised camera coordinates.
//
// Conventions are COLMAP's (src/colmap/sensor/models.h):
// - Image coordinates are continuous pixels; the centre of the top-left pixel
//   is at (0.5, 0.5), so the default principal point is (width/2, height/2).
// - Normalised camera coordinates are (x/z, y/z) of a point in the camera
//   frame (x right, y down, z forward).
// - Parameter order per model is COLMAP's, e.g. OPENCV: fx, fy, cx, cy, k1,
//   k2, p1, p2.
// - CamFromImg inverts the distortion iteratively, as COLMAP does.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace colmap_lidar {

enum class CameraModelId : int {
  kSimplePinhole = 0,
  kPinhole = 1,
  kSimpleRadial = 2,
  kRadial = 3,
  kOpenCV = 4,
  kOpenCVFisheye = 5,
  kFullOpenCV = 6,
  kFOV = 7,
  kSimpleRadialFisheye = 8,
  kRadialFisheye = 9,
  kThinPrismFisheye = 10,
};

// Throws std::invalid_argument("unknown camera model id N") for ids outside
// COLMAP's list.
CameraModelId CameraModelIdFromInt(int model_id);
// "SIMPLE_PINHOLE", "PINHOLE", ... as COLMAP spells them.
std::string CameraModelIdToName(CameraModelId model_id);
// Throws std::invalid_argument naming the unknown model.
CameraModelId CameraModelNameToId(const std::string& model_name);
// Number of parameters of the model (e.g. 8 for OPENCV).
int CameraModelNumParams(CameraModelId model_id);
// Number of focal lengths, the model's first parameters (1 for SIMPLE_*
// and RADIAL*, 2 for the others).
int CameraModelNumFocalLengths(CameraModelId model_id);
// True where this project implements the image <-> camera mappings:
// SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, OPENCV_FISHEYE,
// FULL_OPENCV.
bool CameraModelHasMapping(CameraModelId model_id);

struct Camera {
  uint32_t camera_id = 0;
  CameraModelId model_id = CameraModelId::kPinhole;
  uint64_t width = 0;
  uint64_t height = 0;
  std::vector<double> params;
  // Database column `prior_focal_length` (not stored in sparse models).
  bool has_prior_focal_length = false;

  std::string ModelName() const { return CameraModelIdToName(model_id); }
  // Throws std::invalid_argument if params.size() does not match the model.
  void CheckParams() const;

  double MeanFocalLength() const;

  // Normalised camera coordinates (x/z, y/z) -> distorted pixel.
  // Throws std::invalid_argument for a model without mapping.
  Eigen::Vector2d ImgFromCam(const Eigen::Vector2d& cam_point) const;
  // Pixel -> normalised camera coordinates (undistorted).
  Eigen::Vector2d CamFromImg(const Eigen::Vector2d& image_point) const;

  // Camera of a model with default parameters as COLMAP's
  // InitializeWithFocalLength: focal lengths = focal_length, principal point
  // at the image centre, distortion zero (FOV: omega = 0.01, as COLMAP).
  static Camera FromFocalLength(CameraModelId model_id, double focal_length,
                                uint64_t width, uint64_t height);
};

}  // namespace colmap_lidar
