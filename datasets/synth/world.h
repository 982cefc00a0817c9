// The synthetic world of a dataset: the scene, the stations' true poses and
// the true calibration of the stereo + LiDAR rig, built from the generator's
// options (trajectory, number of stations, seed, ...).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "colmap_ext/camera_models.h"
#include "base/rigid3.h"
#include "datasets/synth/scene.h"

namespace colmap_lidar::synth {

enum class Trajectory {
  kLoop,      // around a rectangular building, cameras facing its facades
  kCorridor,  // a straight line along a wall (degenerate for the extrinsic)
  kSparse,    // the loop with wide spacing: little overlap between stations
  // The loop around a bare rectangular building (flat walls, flat ground, no
  // pillars, boxes or trees) whose walls carry a regular grid of identical
  // window-like panels filling most of each view: shifts along a wall by the
  // panel spacing, and turns by the footprint's symmetry, look the same to
  // the cameras and to the LiDAR (issue 11).
  kFacade,
};
// "loop", "corridor", "sparse", "facade"; TrajectoryFromName throws
// std::invalid_argument naming the unknown trajectory.
std::string TrajectoryName(Trajectory trajectory);
Trajectory TrajectoryFromName(const std::string& name);

struct WorldOptions {
  int num_stations = 20;              // 1 to 100000
  Trajectory trajectory = Trajectory::kLoop;
  uint32_t seed = 1;                  // scene, textures and pose jitter
  double standoff = 4.0;              // metres from the cameras to the facade
  double station_spacing = 0;         // metres; 0 = 1.0 (loop, corridor), 2.2 (sparse), 1.5 (facade)
  double pose_jitter = 1.0;           // scale of the random pose perturbation, 0 = none
  // Repeated signs (loop, corridor, sparse; the facade's panels replace them).
  int num_sign_designs = 2;           // distinct repeated signs
  int sign_instances = 4;             // places each design appears (at most N/4 in all)
  // Metres over which the signs' heights spread (centres in 1.8 +- spread/2,
  // at most 1 m): identical signs at different heights, as repeated windows
  // on different floors. 0 = every sign at 1.8 m.
  double sign_height_spread = 0;
  // Facade panels: 1.3 x 1.15 m, in rows 1.35 m apart from 0.1 m up, their
  // centres `panel_spacing` apart along each wall (0 = 1.5 m; at least
  // 1.4 m), designs 0 .. panel_designs - 1 cycled along each row (1 = every
  // panel identical).
  double panel_spacing = 0;
  int panel_designs = 1;
  // Cameras: PINHOLE, or OPENCV with small distortion.
  int width = 1024;                   // pixels
  int height = 768;                   // pixels
  double horizontal_fov_deg = 45;     // degrees
  double baseline = 0.4;              // metres, right camera along the left's +x
  bool distortion = false;            // OPENCV k1 = -0.04, k2 = 0.01, p1, p2 = 5e-4
  bool Check(std::string* error) const;
  double SpacingOrDefault() const;
  double PanelSpacingOrDefault() const;
};

// The facade trajectory's panels (metres).
constexpr double kPanelWidth = 1.3;
constexpr double kPanelHeight = 1.15;
constexpr double kPanelRowPitch = 1.35;
constexpr double kPanelFirstRow = 0.1;  // lower edge of the lowest row

struct Station {
  std::string name;  // "000000", ...: the file name stem of its images and scan
  Rigid3d rig_from_world;  // rig = left camera
};

struct World {
  Scene scene;
  std::vector<Station> stations;
  Camera left_camera, right_camera;  // camera_id 1 and 2
  Rigid3d right_from_left;           // cam_from_rig of the right camera
  Rigid3d lidar_from_rig;            // the true extrinsic
  std::vector<int> sign_stations;    // stations that face a sign
  std::vector<int> walls;            // the facades' primitives (corridor: faced wall, then the one behind)
  double spacing = 0;                // station spacing used, metres
};

// Deterministic: the same options give the same world.
World BuildWorld(const WorldOptions& options);

}  // namespace colmap_lidar::synth
