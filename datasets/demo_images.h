// Textured-wall stereo views with known geometry: the input of the interop
// demo and of the tests that drive the real `colmap` program.
//
// A richly textured wall folded into a concave corner (two planes meeting at
// the vertical line x = z = 0; seeded random shapes and noise at several
// scales, so that SIFT finds and matches many features, and not planar, so
// that COLMAP's two-view geometries are CALIBRATED) is seen by a calibrated stereo pair from `num_stations` positions. Images are
// written as PNG into IMAGES/left/<station>.png and IMAGES/right/<station>.png.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "colmap_ext/camera_models.h"
#include "base/rigid3.h"
#include "colmap_ext/sparse_model.h"

namespace colmap_lidar {

struct DemoImagesOptions {
  int num_stations = 4;            // stations (left + right image each), >= 1
  int width = 640;                 // image width in pixels
  int height = 480;                // image height in pixels
  double focal_length = 520.0;     // pixels (PINHOLE, fx = fy)
  double baseline = 0.3;           // metres, right camera at +x of the left
  double distance = 3.0;           // metres from the first station to the wall
  double station_spacing = 0.35;   // metres between consecutive stations
  uint32_t seed = 1;               // texture and jitter of the poses
  bool Check(std::string* error) const;
};

struct DemoView {
  std::string name;  // "left/000000.png", relative to the image folder
  Rigid3d cam_from_world;
};

struct DemoImages {
  Camera camera;  // PINHOLE, shared by left and right
  std::vector<DemoView> views;
};

// The true poses as a COLMAP model without points: camera 1 for left/ and
// camera 2 for right/ (both `camera`), image ids 1, 2, ... in view order.
SparseModel DemoGroundTruthModel(const DemoImages& demo);

// Renders and writes the views into `image_path` (created if missing).
// Throws std::invalid_argument for bad options, std::runtime_error naming the
// file if a PNG cannot be written.
DemoImages WriteDemoImages(const DemoImagesOptions& options,
                           const std::string& image_path);

}  // namespace colmap_lidar
