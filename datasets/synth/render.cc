#include "datasets/synth/render.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

namespace colmap_lidar::synth {
namespace {

// About standard normal from a hash: the sum of four 16-bit uniforms,
// centred and scaled to unit variance (Irwin-Hall), cheap enough per pixel.
double HashGaussian(uint64_t h) {
  double sum = 0;
  for (int k = 0; k < 4; ++k) sum += static_cast<double>((h >> (16 * k)) & 0xFFFF);
  return (sum * (1.0 / 65536.0) - 2.0) * std::sqrt(3.0);
}

// Casts the ray of pixel (u, v) among `candidates` and writes its colour
// (with image noise) and depth.
void ShadePixel(const Scene& scene, const CameraRays& rays, const Eigen::Matrix3d& rotation,
                const Eigen::Vector3d& center, const RenderOptions& options,
                uint64_t noise_seed, const std::vector<int>& candidates, int u, int v,
                RenderedView* view) {
  const size_t pixel = static_cast<size_t>(v) * view->width + u;
  const Eigen::Vector3d& ray_in_cam = rays.rays[pixel];
  const Eigen::Vector3d direction = rotation * ray_in_cam;
  Eigen::Vector3f color;
  Hit hit;
  // t is the depth z because the camera ray has z = 1.
  if (scene.Intersect(center, direction, options.max_depth, &candidates, &hit)) {
    const double ray_length = ray_in_cam.norm();
    const double cos_incidence = std::max(0.2, std::abs(hit.normal.dot(direction)) / ray_length);
    const double footprint = hit.t * ray_length / rays.focal / cos_incidence;
    color = scene.Shade(hit, footprint);
    view->depth[pixel] = static_cast<float>(hit.t);
  } else {
    // Sky: a smooth gradient without features.
    const float up = static_cast<float>(std::max(0.0, direction.normalized().z()));
    color = Eigen::Vector3f(0.62f, 0.72f, 0.86f) + up * Eigen::Vector3f(0.1f, 0.1f, 0.08f);
  }
  const double noise = options.noise_sigma * HashGaussian(Hash(noise_seed, pixel));
  for (int c = 0; c < 3; ++c) {
    view->rgb[3 * pixel + c] =
        static_cast<uint8_t>(std::clamp(std::lround(255.0 * color[c] + noise), 0L, 255L));
  }
}

}  // namespace

CameraRays::CameraRays(const Camera& camera)
    : width(static_cast<int>(camera.width)),
      height(static_cast<int>(camera.height)),
      focal(camera.MeanFocalLength()) {
  rays.resize(static_cast<size_t>(width) * height);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      // Pixel centres at (u + 0.5, v + 0.5), COLMAP's convention.
      rays[static_cast<size_t>(v) * width + u] =
          camera.CamFromImg(Eigen::Vector2d(u + 0.5, v + 0.5)).homogeneous();
    }
  }
}

RenderedView RenderView(const Scene& scene, const CameraRays& rays,
                        const Rigid3d& cam_from_world, const RenderOptions& options,
                        uint64_t noise_seed) {
  RenderedView view;
  view.width = rays.width;
  view.height = rays.height;
  view.rgb.resize(static_cast<size_t>(view.width) * view.height * 3);
  view.depth.assign(static_cast<size_t>(view.width) * view.height, 0.f);
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  const Eigen::Vector3d center = world_from_cam.translation;
  const Eigen::Matrix3d rotation = world_from_cam.rotation.toRotationMatrix();

  // Cull per tile of pixels: a primitive is a candidate for a tile if its
  // bounding sphere reaches into the cone around the tile's rays.
  const std::vector<int> in_range = scene.PrimitivesNear(center, options.max_depth);
  constexpr int kTile = 32;
  std::vector<int> candidates;
  for (int v0 = 0; v0 < view.height; v0 += kTile) {
    for (int u0 = 0; u0 < view.width; u0 += kTile) {
      const int u1 = std::min(view.width, u0 + kTile), v1 = std::min(view.height, v0 + kTile);
      auto ray_at = [&](int u, int v) {
        return (rotation * rays.rays[static_cast<size_t>(v) * view.width + u]).normalized();
      };
      const Eigen::Vector3d axis = ray_at((u0 + u1) / 2, (v0 + v1) / 2);
      double half_angle = 0;
      for (const Eigen::Vector3d& corner : {ray_at(u0, v0), ray_at(u1 - 1, v0),
                                            ray_at(u0, v1 - 1), ray_at(u1 - 1, v1 - 1)}) {
        half_angle = std::max(half_angle, std::acos(std::clamp(axis.dot(corner), -1.0, 1.0)));
      }
      half_angle += 0.01;
      candidates.clear();
      for (int index : in_range) {
        const Primitive& p = scene.primitives()[static_cast<size_t>(index)];
        const Eigen::Vector3d to = p.bound_center - center;
        const double distance = to.norm();
        if (distance <= p.bound_radius ||
            std::acos(std::clamp(to.dot(axis) / distance, -1.0, 1.0)) <=
                half_angle + std::asin(p.bound_radius / distance)) {
          candidates.push_back(index);
        }
      }
      for (int v = v0; v < v1; ++v) {
        for (int u = u0; u < u1; ++u) {
          ShadePixel(scene, rays, rotation, center, options, noise_seed, candidates, u, v, &view);
        }
      }
    }
  }
  return view;
}

bool LidarOptions::Check(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (num_beams < 1 || num_beams > 512) return fail("lidar num_beams must be in [1, 512]");
  if (!(vertical_fov_deg >= 0 && vertical_fov_deg <= 180)) {
    return fail("lidar vertical_fov_deg must be in [0, 180]");
  }
  if (!(azimuth_step_deg >= 0.05 && azimuth_step_deg <= 90)) {
    return fail("lidar azimuth_step_deg must be in [0.05, 90]");
  }
  if (num_motor_steps < 1 || num_motor_steps > 3600) {
    return fail("lidar num_motor_steps must be in [1, 3600]");
  }
  if (!(range_noise >= 0 && range_noise < 1)) return fail("lidar range_noise must be in [0, 1) m");
  if (!(min_range >= 0 && max_range > min_range)) {
    return fail("lidar ranges must satisfy 0 <= min_range < max_range");
  }
  return true;
}

PointCloud SimulateScan(const Scene& scene, const Rigid3d& lidar_from_world,
                        const LidarOptions& options, uint64_t seed) {
  const Rigid3d world_from_lidar = lidar_from_world.Inverse();
  const Eigen::Vector3d origin = world_from_lidar.translation;
  const Eigen::Matrix3d rotation = world_from_lidar.rotation.toRotationMatrix();
  const std::vector<int> candidates = scene.PrimitivesNear(origin, options.max_range);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, options.range_noise);
  const int num_azimuths = static_cast<int>(std::lround(360.0 / options.azimuth_step_deg));
  PointCloud cloud;
  for (int m = 0; m < options.num_motor_steps; ++m) {
    // The motor turns the spinning head about the LiDAR's x axis.
    const Eigen::Matrix3d motor =
        Eigen::AngleAxisd(M_PI * m / options.num_motor_steps, Eigen::Vector3d::UnitX())
            .toRotationMatrix();
    for (int a = 0; a < num_azimuths; ++a) {
      const double azimuth = 2 * M_PI * a / num_azimuths;
      for (int b = 0; b < options.num_beams; ++b) {
        const double elevation =
            options.num_beams == 1
                ? 0.0
                : (-0.5 + static_cast<double>(b) / (options.num_beams - 1)) *
                      options.vertical_fov_deg * M_PI / 180.0;
        const Eigen::Vector3d in_head(std::cos(elevation) * std::cos(azimuth),
                                      std::cos(elevation) * std::sin(azimuth),
                                      std::sin(elevation));
        const Eigen::Vector3d in_lidar = motor * in_head;
        Hit hit;
        if (!scene.Intersect(origin, rotation * in_lidar, options.max_range, &candidates,
                             &hit)) {
          continue;
        }
        const double range = hit.t + noise(rng);
        if (range < options.min_range) continue;
        cloud.points.push_back(range * in_lidar);
        cloud.intensities.push_back(scene.Reflectance(hit));
      }
    }
  }
  return cloud;
}

}  // namespace colmap_lidar::synth
