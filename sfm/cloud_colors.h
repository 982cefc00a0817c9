// Colours from the images: of the model's points (the first image of each
// track) and of the merged LiDAR cloud (each point from the nearest station
// whose image sees it).
#pragma once

#include <cstdint>
#include <map>
#include <ostream>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "base/rigid3.h"
#include "colmap_ext/camera_models.h"
#include "lidar/point_cloud.h"

namespace colmap_lidar {

// The images of a folder as COLMAP's image_path holds them, read when first
// asked for (stb: PNG, JPEG, ...) and kept until released. An image that
// cannot be read is warned about once; its pixels are then absent.
class ImageColors {
 public:
  ImageColors(std::string image_path, std::ostream& err)
      : image_path_(std::move(image_path)), err_(err) {}
  // The colour at a pixel (COLMAP's convention: the top-left pixel's centre
  // is (0.5, 0.5)); false outside the image or when it cannot be read.
  bool Lookup(const std::string& name, const Eigen::Vector2d& pixel, Rgb* color);
  // Mid grey where Lookup fails.
  Rgb At(const std::string& name, const Eigen::Vector2d& pixel);
  // Reads the image now (Lookup reads it on first use, which is not safe
  // from several threads; Lookup of a preloaded image is).
  void Preload(const std::string& name) { Load(name); }
  void Release(const std::string& name) { images_.erase(name); }
  bool empty_path() const { return image_path_.empty(); }

 private:
  struct Loaded {
    int width = 0, height = 0;
    std::vector<unsigned char> rgb;
  };
  const Loaded& Load(const std::string& name);
  std::string image_path_;
  std::ostream& err_;
  std::map<std::string, Loaded> images_;
};

// One camera image of a station, for colouring the cloud.
struct ColoringView {
  std::string image_name;  // under the image folder
  Camera camera;
  Rigid3d cam_from_world;
};

// A station for colouring: where it is, its images (left first) and its own
// scan in the world frame (the depth that hides what its images cannot see).
struct ColoringStation {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  std::vector<ColoringView> views;
  std::string scan_path;      // empty: no depth test for this station
  Rigid3d world_from_lidar;   // of the scan
};

struct CloudColoringOptions {
  // Each point tries this many stations, nearest first.
  int num_candidate_stations = 4;
  // The depth test: a point is hidden in a view where its station's scan
  // has a return nearer than the point by more than
  // max(occlusion_margin_m, occlusion_margin_ratio * depth), within
  // depth_cell_px pixels (the scan's returns are sparser than the pixels).
  double occlusion_margin_m = 0.1;
  double occlusion_margin_ratio = 0.03;
  int depth_cell_px = 4;
  int num_threads = -1;
  bool Check(std::string* error) const;
};

struct CloudColoringStats {
  size_t num_points = 0;
  size_t num_seen = 0;  // coloured from an image
};

// Gives every point of `cloud` (world frame) a colour and a `seen` flag:
// the colour of the first of its nearest stations with a view in which the
// point projects inside the image, in front of the camera and not behind
// the station's own scan; points no view sees take their intensity as grey
// (mid grey without intensities) and seen = 0. Images are read one station
// at a time from `images`; a scan that cannot be read leaves its station
// without depth test (warning on `err`).
// `colored_by` (optional): per point the station and view that gave its
// colour, (-1, -1) where none did.
CloudColoringStats ColorCloudFromImages(
    const std::vector<ColoringStation>& stations, const CloudColoringOptions& options,
    ImageColors* images, PointCloud* cloud, std::ostream& err,
    std::vector<std::pair<int, int>>* colored_by = nullptr);

}  // namespace colmap_lidar
