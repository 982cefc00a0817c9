// Conversion of a KITTI odometry sequence (rectified colour stereo cam2/cam3,
// Velodyne scans, calib.txt, ground-truth poses) into the project's dataset
// layout:
//
//   DATASET/images/left/<station>.png    KITTI cam2
//   DATASET/images/right/<station>.png   KITTI cam3
//   DATASET/lidar/<station>.bin          KITTI scan, copied as is (stations
//                                        without a scan have no file)
//   DATASET/rig.json                     calibration (colmap_ext/rig_config.h)
//   DATASET/ground_truth/                COLMAP text model of the true poses of
//                                        every image, plus rig.json (for KITTI
//                                        the calibration is the truth)
//
// Input layout (../shared/data/kitti_odom_seq02/SOURCE.md): left/, right/,
// lidar/ hold the frames with LiDAR; extra_stereo_no_lidar/left|right/ hold
// further stereo-only frames. Frame names are the 0-based frame index
// ("000012.png"), which is also the line of the pose file.
//
// KITTI conventions converted here:
// - P_i = K [I | t_i] maps rectified camera-0 coordinates to pixels of camera
//   i, so X_cam_i = X_cam0 + t_i with t_i = K^-1 P_i[:,3].
// - KITTI pixels put the centre of the top-left pixel at (0, 0), COLMAP's at
//   (0.5, 0.5): the principal point gains 0.5 in x and y.
// - Tr = cam0_from_velo; pose line k = world_from_cam0 at frame k.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "base/rigid3.h"
#include "colmap_ext/sparse_model.h"
#include "colmap_ext/rig_config.h"

namespace colmap_lidar {

// KITTI camera indices of the colour pair used as left / right.
constexpr int kKittiLeftCamera = 2;
constexpr int kKittiRightCamera = 3;

// calib.txt of the KITTI odometry benchmark.
struct KittiCalibration {
  // P[i]: pixels of rectified camera i (KITTI convention) from homogeneous
  // rectified camera-0 coordinates.
  std::array<Matrix3x4d, 4> P;
  // cam0_from_velo as stored (its rotation is orthonormal only to ~1e-6).
  Matrix3x4d Tr;

  // t_i = K^-1 P[i][:,3], i.e. camera i from camera 0 is [I | t_i].
  Eigen::Vector3d CameraOffset(int i) const;
  Rigid3d CamFromCam0(int i) const;
  // PINHOLE parameters fx, fy, cx, cy of camera i in COLMAP's pixel
  // convention (cx + 0.5, cy + 0.5).
  std::vector<double> PinholeParams(int i) const;
  // Tr with its rotation projected onto SO(3).
  Rigid3d Cam0FromVelo() const;
};

// Reads "KEY: v0 .. v11" lines; P0..P3 and Tr are required, other keys are
// ignored. Each P must have the form K [I | t] (K upper triangular with
// K(2,2) = 1, no skew, positive focal lengths). Throws std::runtime_error
// naming the file, the key (or line) and the problem.
KittiCalibration ReadKittiCalibration(const std::string& path);

// Reads a KITTI pose file: line k holds 12 numbers, the row-major 3x4
// world_from_cam0 of frame k; rotations are projected onto SO(3). Throws
// std::runtime_error naming the file and line if a line is not 12 numbers.
std::vector<Rigid3d> ReadKittiPoses(const std::string& path);

// Width and height from the IHDR chunk of a PNG file. Throws
// std::runtime_error naming the file if it is not a PNG.
Eigen::Vector2i ReadPngImageSize(const std::string& path);

struct KittiConvertOptions {
  std::string kitti_path;   // the KITTI sequence folder (read only)
  std::string output_path;  // dataset folder, created if missing
  // Ground-truth pose file, relative to kitti_path.
  std::string poses_file = "poses_gt_02.txt";
  int max_stations = 20;    // convert at most this many frames, >= 1
  bool include_extra_stereo = true;  // also the stereo-only frames
  // Replace an existing dataset in output_path (its images/, lidar/,
  // ground_truth/ and rig.json are removed first); without it, an output
  // folder holding rig.json is refused.
  bool overwrite = false;
  // Non-empty paths, max_stations >= 1, neither folder inside the other.
  bool Check(std::string* error) const;
};

struct KittiConvertResult {
  int num_stations = 0;              // stereo pairs written
  int num_scans = 0;                 // of these, stations with a LiDAR scan
  std::vector<std::string> stations; // station names, e.g. "000000"
  RigConfig rig;                     // as written to rig.json
  SparseModel ground_truth;          // as written to ground_truth/
};

// Converts the first options.max_stations frames (in frame order) of the
// sequence. All inputs are checked before anything is written; rig.json is
// written last, so an interrupted conversion leaves no rig.json. Throws
// std::invalid_argument for bad options and std::runtime_error naming the
// file and the problem for broken input or an existing dataset.
KittiConvertResult ConvertKittiSequence(const KittiConvertOptions& options);

}  // namespace colmap_lidar
