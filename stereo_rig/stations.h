// Stations: one stop of the robot, its left image, its right image and its
// LiDAR scan (docs/DATASET_FORMAT.md).
//
// A database image belongs to the rig camera whose image_prefix starts its
// name; the station name is the rest of the name without its extension
// ("left/000012.png" -> left camera, station "000012"). The left camera is the
// rig's reference camera. A station's scan is <lidar_path>/<station> with the
// first of the extensions .pcd, .ply, .bin that exists.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "colmap_ext/camera_models.h"
#include "colmap_ext/database.h"
#include "colmap_ext/rig_config.h"

namespace colmap_lidar {

// Side of a station's image: the left camera is the rig's reference camera.
enum StationCamera : int { kLeftCamera = 0, kRightCamera = 1 };

struct Station {
  std::string name;                       // "000012"
  std::optional<uint32_t> left_image_id;  // database image ids
  std::optional<uint32_t> right_image_id;
  std::string lidar_path;  // the scan file; empty if there is none

  std::optional<uint32_t> image_id(StationCamera camera) const {
    return camera == kLeftCamera ? left_image_id : right_image_id;
  }
  bool has_stereo() const { return left_image_id && right_image_id; }
  bool has_scan() const { return !lidar_path.empty(); }
};

// Where an image sits: the index of its station in StationSet::stations and
// its side.
struct StationImage {
  int station_index = -1;
  StationCamera camera = kLeftCamera;
};

struct StationSet {
  // Sorted by name. Stations lacking an image or a scan are kept; each such
  // lack has its line in `warnings`.
  std::vector<Station> stations;
  // Names of the database images that match no image_prefix of the rig.
  std::vector<std::string> unmatched_images;
  // One line per station lacking an image or a scan, in station order, e.g.
  // "station 000003: no LiDAR scan in /data/lidar (.pcd, .ply or .bin); it
  // takes no part in the LiDAR checks".
  std::vector<std::string> warnings;
  // Database image id -> its station and side, for every grouped image.
  std::map<uint32_t, StationImage> station_of_image;
};

// Groups `images` into stations with the rig `rig`, which must have exactly
// two cameras (a stereo station): the reference camera is the left one.
// `lidar_path` is the folder of the scans; if empty, no scans are looked up
// and no station warns about its scan.
//
// Throws std::invalid_argument if the rig does not have two cameras, exactly
// one of them the reference;
// std::runtime_error if `lidar_path` is given but is not a folder, if no image
// matches any prefix of the rig (the message names the prefixes and an image),
// if two images give the same camera of the same station (e.g.
// "left/000012.png" and "left/000012.jpg"), or if a name is a prefix alone.
StationSet GroupImagesIntoStations(const std::vector<DatabaseImage>& images, const RigConfig& rig,
                                   const std::string& lidar_path);

// Writes each line of stations.warnings and, if images match no camera of
// the rig, one line about them to `log`, each as "warning: ...".
void LogStationWarnings(const StationSet& stations, const std::string& rig_config_path,
                        std::ostream& log);

// The scan of `station` in `lidar_path`: the first of <station>.pcd, .ply,
// .bin that is a file, or "" if none is.
std::string FindLidarScan(const std::string& lidar_path, const std::string& station);

// A database camera whose model or parameters differ from the intrinsics the
// rig config gives for a rig camera whose images use it.
struct IntrinsicsMismatch {
  uint32_t camera_id = 0;    // database camera
  int rig_camera_index = 0;  // index into RigConfig::cameras
  // E.g. "database camera 2 (images right/...): SIMPLE_RADIAL [1200, 512,
  // 384, 0], rig config: PINHOLE [1236.08, 1236.08, 512, 384]".
  std::string description;
};

// Lists, for every rig camera that gives camera_model_name and camera_params,
// each database camera used by its images (by image_prefix) whose model or
// params are not exactly the rig's, in (camera_id, rig camera) order. A
// database camera shared by images of two rig cameras is listed for each rig
// camera it differs from; its description says that it is shared. Writing the
// rig's intrinsics is left to the caller.
//
// Throws std::runtime_error if an image refers to a camera not in `cameras`.
std::vector<IntrinsicsMismatch> CheckRigIntrinsicsAgainstDatabase(
    const std::vector<Camera>& cameras, const std::vector<DatabaseImage>& images,
    const RigConfig& rig);

}  // namespace colmap_lidar
