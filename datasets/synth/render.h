// Rendering the synthetic world: camera images (with their depth) and
// rotating-LiDAR scans.
#pragma once

#include <cstdint>
#include <vector>

#include "colmap_ext/camera_models.h"
#include "base/rigid3.h"
#include "lidar/point_cloud.h"
#include "datasets/synth/scene.h"

namespace colmap_lidar::synth {

// The ray (x/z, y/z, 1) of every pixel centre of a camera, undistorted once.
struct CameraRays {
  int width = 0, height = 0;
  double focal = 0;  // mean focal length, pixels
  std::vector<Eigen::Vector3d> rays;  // row-major, pixel (u, v) at v * width + u
  explicit CameraRays(const Camera& camera);
};

struct RenderedView {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;   // row-major, 3 bytes per pixel
  std::vector<float> depth;   // z in the camera frame, metres; 0 where nothing is hit
};

struct RenderOptions {
  double max_depth = 60;      // metres
  double noise_sigma = 1.5;   // image noise, 8-bit grey levels
};

// Renders one view. `noise_seed` makes the image noise of each view its own
// and reproducible.
RenderedView RenderView(const Scene& scene, const CameraRays& rays,
                        const Rigid3d& cam_from_world, const RenderOptions& options,
                        uint64_t noise_seed);

// A VLP-16-like multi-beam head spinning about its z axis, swept by a motor
// about the LiDAR's x axis through 180 degrees, so that the scan covers the
// sphere. Points are in the LiDAR frame (x forward, y left, z up).
struct LidarOptions {
  int num_beams = 16;                 // beams, evenly over [-fov/2, fov/2]
  double vertical_fov_deg = 30;       // degrees
  double azimuth_step_deg = 0.8;      // degrees between firings of the head
  int num_motor_steps = 24;           // head orientations over 180 degrees
  double range_noise = 0.015;         // metres, Gaussian along the beam
  double min_range = 0.5;             // metres
  double max_range = 50;              // metres
  bool Check(std::string* error) const;
};

PointCloud SimulateScan(const Scene& scene, const Rigid3d& lidar_from_world,
                        const LidarOptions& options, uint64_t seed);

}  // namespace colmap_lidar::synth
