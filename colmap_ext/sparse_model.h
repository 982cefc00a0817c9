// COLMAP sparse models (cameras, images, points3D) in binary and text,
// byte-compatible with COLMAP 3.8, plus the optional rigs.bin / frames.bin of
// COLMAP 3.12+.
//
// Readers throw std::runtime_error naming the file, the record and what is
// wrong (e.g. "images.bin: truncated in image 3 of 10"). Writers write into
// a temporary folder beside the target and rename it into place, so an
// interrupted write leaves no half-written model.
#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "colmap_ext/camera_models.h"
#include "base/rigid3.h"

namespace colmap_lidar {

constexpr uint64_t kInvalidPoint3DId = std::numeric_limits<uint64_t>::max();

struct Point2D {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  uint64_t point3D_id = kInvalidPoint3DId;
  bool HasPoint3D() const { return point3D_id != kInvalidPoint3DId; }
};

struct Image {
  uint32_t image_id = 0;
  uint32_t camera_id = 0;
  std::string name;
  Rigid3d cam_from_world;
  std::vector<Point2D> points2D;
};

// A keypoint of an image: an element of a point's track.
struct TrackElement {
  uint32_t image_id = 0;
  uint32_t point2D_idx = 0;
  bool operator==(const TrackElement& o) const {
    return image_id == o.image_id && point2D_idx == o.point2D_idx;
  }
};

struct Point3D {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  Eigen::Matrix<uint8_t, 3, 1> color = Eigen::Matrix<uint8_t, 3, 1>::Zero();
  double error = -1.0;  // mean reprojection error in pixels; -1 if unknown
  std::vector<TrackElement> track;
};

// Rig of the 3.12+ layout: the reference sensor has the identity pose; each
// other camera carries cam_from_rig. Only cameras are written as sensors.
struct RigSensor {
  uint32_t camera_id = 0;
  bool has_pose = true;
  Rigid3d sensor_from_rig;
};
struct Rig {
  uint32_t rig_id = 0;
  uint32_t ref_camera_id = 0;
  std::vector<RigSensor> sensors;  // non-reference sensors
};
struct Frame {
  uint32_t frame_id = 0;
  uint32_t rig_id = 0;
  Rigid3d rig_from_world;
  std::vector<uint32_t> image_ids;  // data of the frame (camera images)
};

struct SparseModel {
  std::map<uint32_t, Camera> cameras;
  std::map<uint32_t, Image> images;
  std::map<uint64_t, Point3D> points3D;
  // Optional; written as rigs.bin / frames.bin when non-empty.
  std::vector<Rig> rigs;
  std::vector<Frame> frames;

  size_t NumObservations() const;
  // Checks references: images -> cameras, tracks -> images/points2D and the
  // points2D -> point3D back references. Throws std::runtime_error naming the
  // first inconsistency.
  void CheckConsistency() const;
};

enum class ModelFormat { kBinary, kText };

// Reads cameras/images/points3D (.bin or .txt, whichever the folder holds;
// binary wins when both exist). Throws naming the folder when neither exists.
SparseModel ReadSparseModel(const std::string& path);
SparseModel ReadSparseModelBinary(const std::string& path);
SparseModel ReadSparseModelText(const std::string& path);

// Writes the model into folder `path` (created if missing). Files are first
// written into a temporary sibling folder and then moved in, each replacing
// the file of the same name.
void WriteSparseModel(const SparseModel& model, const std::string& path,
                      ModelFormat format = ModelFormat::kBinary);

// Single-file readers / writers, for tests and tools.
std::map<uint32_t, Camera> ReadCamerasBinary(const std::string& file);
std::map<uint32_t, Image> ReadImagesBinary(const std::string& file);
std::map<uint64_t, Point3D> ReadPoints3DBinary(const std::string& file);
std::map<uint32_t, Camera> ReadCamerasText(const std::string& file);
std::map<uint32_t, Image> ReadImagesText(const std::string& file);
std::map<uint64_t, Point3D> ReadPoints3DText(const std::string& file);

}  // namespace colmap_lidar
