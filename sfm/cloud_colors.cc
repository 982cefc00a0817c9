#include "sfm/cloud_colors.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <stb_image.h>

#include "base/parallel.h"
#include "lidar/scan_io.h"

namespace colmap_lidar {

const ImageColors::Loaded& ImageColors::Load(const std::string& name) {
  auto it = images_.find(name);
  if (it != images_.end()) return it->second;
  Loaded loaded;
  if (!image_path_.empty()) {
    int channels = 0;
    unsigned char* data = stbi_load((image_path_ + "/" + name).c_str(), &loaded.width,
                                    &loaded.height, &channels, 3);
    if (data == nullptr) {
      err_ << "warning: " << image_path_ << "/" << name
           << ": cannot read the image; its points are grey\n";
    } else {
      loaded.rgb.assign(data, data + static_cast<size_t>(loaded.width) * loaded.height * 3);
      stbi_image_free(data);
    }
  }
  return images_.emplace(name, std::move(loaded)).first->second;
}

bool ImageColors::Lookup(const std::string& name, const Eigen::Vector2d& pixel, Rgb* color) {
  const Loaded& image = Load(name);
  if (image.rgb.empty() || !(pixel.x() >= 0) || !(pixel.y() >= 0)) return false;
  const double x = std::floor(pixel.x()), y = std::floor(pixel.y());
  if (x >= image.width || y >= image.height) return false;
  const size_t offset = (static_cast<size_t>(y) * image.width + static_cast<size_t>(x)) * 3;
  *color = Rgb(image.rgb[offset], image.rgb[offset + 1], image.rgb[offset + 2]);
  return true;
}

Rgb ImageColors::At(const std::string& name, const Eigen::Vector2d& pixel) {
  Rgb color(128, 128, 128);
  Lookup(name, pixel, &color);
  return color;
}

bool CloudColoringOptions::Check(std::string* error) const {
  if (num_candidate_stations < 1) {
    if (error) *error = "num_candidate_stations must be at least 1";
    return false;
  }
  if (!(occlusion_margin_m >= 0) || !(occlusion_margin_ratio >= 0)) {
    if (error) *error = "occlusion margins must not be negative";
    return false;
  }
  if (depth_cell_px < 1) {
    if (error) *error = "depth_cell_px must be at least 1";
    return false;
  }
  return true;
}

namespace {

// The pixel of a world point in a view and its depth; false behind the
// camera or outside the image.
bool Project(const ColoringView& view, const Eigen::Vector3d& point_in_world, Eigen::Vector2d* pixel,
             double* depth) {
  const Eigen::Vector3d p = view.cam_from_world * point_in_world;
  if (!(p.z() > 1e-3)) return false;
  // Far outside the field of view a distortion polynomial can fold a point
  // back into the image: such points are not seen.
  const double max_tan = 1.5 * static_cast<double>(std::max(view.camera.width, view.camera.height)) /
                         view.camera.MeanFocalLength();
  if (std::abs(p.x()) > max_tan * p.z() || std::abs(p.y()) > max_tan * p.z()) return false;
  *pixel = view.camera.ImgFromCam(p.head<2>() / p.z());
  *depth = p.z();
  return pixel->x() >= 0 && pixel->y() >= 0 && pixel->x() < static_cast<double>(view.camera.width) &&
         pixel->y() < static_cast<double>(view.camera.height);
}

// The nearest return of a scan per cell of a view, for the depth test.
class DepthCells {
 public:
  DepthCells(const ColoringView& view, int cell)
      : view_(view),
        cell_(cell),
        cols_(static_cast<int>(view.camera.width) / cell + 1),
        rows_(static_cast<int>(view.camera.height) / cell + 1),
        nearest_(static_cast<size_t>(cols_) * rows_, std::numeric_limits<float>::infinity()) {}
  void Add(const Eigen::Vector3d& point_in_world) {
    Eigen::Vector2d pixel;
    double depth = 0;
    if (!Project(view_, point_in_world, &pixel, &depth)) return;
    float& d = nearest_[Index(pixel)];
    d = std::min(d, static_cast<float>(depth));
  }
  // The nearest return within one cell of `pixel` (infinite if none).
  double NearestAround(const Eigen::Vector2d& pixel) const {
    const int cx = static_cast<int>(pixel.x()) / cell_, cy = static_cast<int>(pixel.y()) / cell_;
    float nearest = std::numeric_limits<float>::infinity();
    for (int y = std::max(0, cy - 1); y <= std::min(rows_ - 1, cy + 1); ++y) {
      for (int x = std::max(0, cx - 1); x <= std::min(cols_ - 1, cx + 1); ++x) {
        nearest = std::min(nearest, nearest_[static_cast<size_t>(y) * cols_ + x]);
      }
    }
    return nearest;
  }

 private:
  size_t Index(const Eigen::Vector2d& pixel) const {
    return static_cast<size_t>(static_cast<int>(pixel.y()) / cell_) * cols_ +
           static_cast<int>(pixel.x()) / cell_;
  }
  const ColoringView& view_;
  int cell_, cols_, rows_;
  std::vector<float> nearest_;
};

// Grey of an intensity: values up to 1 are taken as a fraction, larger ones
// as 0-255.
Rgb IntensityGrey(const PointCloud& cloud, size_t i, double scale) {
  if (cloud.intensities.size() != cloud.points.size()) return Rgb(128, 128, 128);
  const double v = std::clamp(static_cast<double>(cloud.intensities[i]) * scale, 0.0, 255.0);
  const auto g = static_cast<uint8_t>(std::isfinite(v) ? v : 128.0);
  return Rgb(g, g, g);
}

}  // namespace

CloudColoringStats ColorCloudFromImages(const std::vector<ColoringStation>& stations,
                                        const CloudColoringOptions& options, ImageColors* images,
                                        PointCloud* cloud, std::ostream& err,
                                        std::vector<std::pair<int, int>>* colored_by) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument("cloud colouring: " + error);
  const size_t n = cloud->points.size();
  const size_t k = std::min<size_t>(static_cast<size_t>(options.num_candidate_stations),
                                    stations.size());
  // Each point's nearest stations, and each station's points with the rank
  // it has for them.
  constexpr uint8_t kUnseen = std::numeric_limits<uint8_t>::max();
  std::vector<uint32_t> candidates(n * k);
  ParallelFor(n, options.num_threads, [&](size_t i) {
    std::vector<std::pair<double, uint32_t>> by_distance(stations.size());
    for (size_t s = 0; s < stations.size(); ++s) {
      by_distance[s] = {(stations[s].center - cloud->points[i]).squaredNorm(),
                        static_cast<uint32_t>(s)};
    }
    std::partial_sort(by_distance.begin(), by_distance.begin() + static_cast<long>(k),
                      by_distance.end());
    for (size_t r = 0; r < k; ++r) candidates[i * k + r] = by_distance[r].second;
  });
  std::vector<std::vector<std::pair<uint32_t, uint8_t>>> points_of_station(stations.size());
  for (size_t i = 0; i < n; ++i) {
    for (size_t r = 0; r < k; ++r) {
      points_of_station[candidates[i * k + r]].emplace_back(static_cast<uint32_t>(i),
                                                            static_cast<uint8_t>(r));
    }
  }
  candidates = {};

  std::vector<uint8_t> best_rank(n, kUnseen);
  std::vector<Rgb> colors(n, Rgb(128, 128, 128));
  if (colored_by) colored_by->assign(n, {-1, -1});
  for (size_t s = 0; s < stations.size(); ++s) {
    const ColoringStation& station = stations[s];
    if (points_of_station[s].empty() || station.views.empty()) continue;
    std::vector<Eigen::Vector3d> scan_in_world;
    if (!station.scan_path.empty()) {
      try {
        scan_in_world = ReadScan(station.scan_path).points;
        for (Eigen::Vector3d& p : scan_in_world) p = station.world_from_lidar * p;
      } catch (const std::exception& e) {
        err << "warning: " << e.what() << "; its images colour the cloud without depth test\n";
      }
    }
    for (size_t v = 0; v < station.views.size(); ++v) {
      const ColoringView& view = station.views[v];
      // The depth of what the view sees: the station's own scan and the
      // cloud's points near the station (the other scans': surfaces the own
      // scan missed between its lines).
      DepthCells depth_cells(view, options.depth_cell_px);
      for (const Eigen::Vector3d& p : scan_in_world) depth_cells.Add(p);
      for (const auto& [i, rank] : points_of_station[s]) depth_cells.Add(cloud->points[i]);
      images->Preload(view.image_name);  // read by the threads below
      const std::vector<std::pair<uint32_t, uint8_t>>& points = points_of_station[s];
      ParallelFor(points.size(), options.num_threads, [&](size_t j) {
        const auto [i, rank] = points[j];
        if (best_rank[i] <= rank) return;  // a nearer station (or this one's left image) saw it
        Eigen::Vector2d pixel;
        double depth = 0;
        if (!Project(view, cloud->points[i], &pixel, &depth)) return;
        const double margin =
            std::max(options.occlusion_margin_m, options.occlusion_margin_ratio * depth);
        if (depth > depth_cells.NearestAround(pixel) + margin) return;
        Rgb color;
        if (!images->Lookup(view.image_name, pixel, &color)) return;
        // A point is in the lists of distinct stations only: no other thread
        // writes entry i now.
        colors[i] = color;
        best_rank[i] = rank;
        if (colored_by) (*colored_by)[i] = {static_cast<int>(s), static_cast<int>(v)};
      });
      images->Release(view.image_name);
    }
  }

  CloudColoringStats stats;
  stats.num_points = n;
  float max_intensity = 0;
  for (float v : cloud->intensities) max_intensity = std::max(max_intensity, v);
  const double scale = max_intensity <= 1.0f ? 255.0 : 1.0;
  cloud->colors.resize(n);
  cloud->seen.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const bool seen = best_rank[i] != kUnseen;
    stats.num_seen += seen ? 1 : 0;
    cloud->seen[i] = seen ? 1 : 0;
    cloud->colors[i] = seen ? colors[i] : IntensityGrey(*cloud, i, scale);
  }
  return stats;
}

}  // namespace colmap_lidar
