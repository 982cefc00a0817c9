#include "datasets/demo_images.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <random>
#include <stdexcept>

#include <stb_image_write.h>

namespace colmap_lidar {
namespace {

// The wall texture covers [-kHalfSize, kHalfSize]^2 metres of the plane z = 0.
constexpr double kHalfSize = 3.0;
constexpr int kTextureSize = 2048;

struct Texture {
  int size = kTextureSize;
  std::vector<float> rgb;  // size * size * 3, values in [0, 1]

  Eigen::Vector3f Sample(double u, double v) const {  // bilinear, clamped
    u = std::clamp(u, 0.0, size - 1.001);
    v = std::clamp(v, 0.0, size - 1.001);
    const int x = static_cast<int>(u), y = static_cast<int>(v);
    const float fx = static_cast<float>(u - x), fy = static_cast<float>(v - y);
    Eigen::Vector3f out = Eigen::Vector3f::Zero();
    const float w[4] = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy};
    const int idx[4] = {y * size + x, y * size + x + 1, (y + 1) * size + x,
                        (y + 1) * size + x + 1};
    for (int k = 0; k < 4; ++k) {
      out += w[k] * Eigen::Vector3f(rgb[3 * idx[k]], rgb[3 * idx[k] + 1],
                                    rgb[3 * idx[k] + 2]);
    }
    return out;
  }
};

// Random filled discs and rectangles of many sizes and colours over a noisy
// background: corners and blobs at every scale, no two places alike.
Texture MakeTexture(std::mt19937& rng) {
  Texture tex;
  const int n = tex.size;
  tex.rgb.assign(static_cast<size_t>(n) * n * 3, 0.5f);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  std::normal_distribution<float> noise(0.f, 0.04f);
  for (float& c : tex.rgb) c = 0.5f + noise(rng);
  const int num_shapes = 9000;
  for (int s = 0; s < num_shapes; ++s) {
    // Log-uniform radius between 3 and 60 texels.
    const float radius = 3.f * std::pow(20.f, unit(rng));
    const float cx = unit(rng) * n, cy = unit(rng) * n;
    const Eigen::Vector3f color(unit(rng), unit(rng), unit(rng));
    const bool disc = unit(rng) < 0.5f;
    const float aspect = 0.4f + 1.2f * unit(rng);
    const int x0 = std::max(0, static_cast<int>(cx - radius * 1.5f));
    const int x1 = std::min(n - 1, static_cast<int>(cx + radius * 1.5f));
    const int y0 = std::max(0, static_cast<int>(cy - radius * 1.5f));
    const int y1 = std::min(n - 1, static_cast<int>(cy + radius * 1.5f));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const float dx = (x - cx) / radius, dy = (y - cy) / (radius * aspect);
        const bool inside = disc ? dx * dx + dy * dy <= 1.f
                                 : std::abs(dx) <= 1.f && std::abs(dy) <= 1.f;
        if (!inside) continue;
        float* p = &tex.rgb[3 * (static_cast<size_t>(y) * n + x)];
        for (int c = 0; c < 3; ++c) p[c] = 0.25f * p[c] + 0.75f * color[c];
      }
    }
  }
  return tex;
}

// The wall is a concave corner, as seen from inside a room: two vertical
// planes through the line x = z = 0 (y is down), each turned by kFoldAngle
// towards the cameras, which stand at z < 0 looking at +z. A point on the
// wall is addressed by its signed arc length along the floor line (negative
// on the left plane) and its height y; the texture is laid on those.
constexpr double kFoldAngle = 40.0 * M_PI / 180.0;

bool IntersectWall(const Eigen::Vector3d& center, const Eigen::Vector3d& ray,
                   double* arc, double* height) {
  double best_t = std::numeric_limits<double>::infinity();
  for (const double side : {-1.0, 1.0}) {
    // In-plane horizontal direction away from the fold, and the normal.
    const Eigen::Vector3d along(side * std::cos(kFoldAngle), 0, -std::sin(kFoldAngle));
    const Eigen::Vector3d normal(-side * std::sin(kFoldAngle), 0, -std::cos(kFoldAngle));
    const double denom = normal.dot(ray);
    if (std::abs(denom) < 1e-12) continue;
    const double t = -normal.dot(center) / denom;
    if (t <= 0 || t >= best_t) continue;
    const Eigen::Vector3d point = center + t * ray;
    const double s = point.dot(along);
    if (s < 0) continue;  // beyond the fold: the other plane
    best_t = t;
    *arc = side * s;
    *height = point.y();
  }
  return std::isfinite(best_t);
}

void WritePng(const std::string& path, int width, int height,
              const std::vector<uint8_t>& rgb) {
  if (stbi_write_png(path.c_str(), width, height, 3, rgb.data(), width * 3) == 0) {
    throw std::runtime_error(path + ": cannot write PNG");
  }
}

}  // namespace

bool DemoImagesOptions::Check(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (num_stations < 1) return fail("num_stations must be at least 1");
  if (width < 64 || height < 64) return fail("width and height must be at least 64");
  if (!(focal_length > 0)) return fail("focal_length must be positive");
  if (!(baseline > 0)) return fail("baseline must be positive");
  if (!(distance > 0.5)) return fail("distance must be above 0.5 m");
  if (!(station_spacing >= 0)) return fail("station_spacing must not be negative");
  return true;
}

SparseModel DemoGroundTruthModel(const DemoImages& demo) {
  SparseModel model;
  Camera left = demo.camera, right = demo.camera;
  left.camera_id = 1;
  right.camera_id = 2;
  model.cameras = {{1, left}, {2, right}};
  uint32_t image_id = 1;
  for (const DemoView& view : demo.views) {
    Image image;
    image.image_id = image_id++;
    image.camera_id = view.name.rfind("left/", 0) == 0 ? 1 : 2;
    image.name = view.name;
    image.cam_from_world = view.cam_from_world;
    model.images[image.image_id] = image;
  }
  return model;
}

DemoImages WriteDemoImages(const DemoImagesOptions& options,
                           const std::string& image_path) {
  std::string error;
  if (!options.Check(&error)) {
    throw std::invalid_argument("demo images: " + error);
  }
  namespace fs = std::filesystem;
  fs::create_directories(fs::path(image_path) / "left");
  fs::create_directories(fs::path(image_path) / "right");

  std::mt19937 rng(options.seed);
  const Texture texture = MakeTexture(rng);

  DemoImages result;
  result.camera = Camera::FromFocalLength(CameraModelId::kPinhole,
                                          options.focal_length,
                                          options.width, options.height);
  result.camera.camera_id = 1;
  const double texels_per_metre = kTextureSize / (2 * kHalfSize);
  std::uniform_real_distribution<double> jitter(-1.0, 1.0);

  for (int s = 0; s < options.num_stations; ++s) {
    // Stations move along a row parallel to the wall with jittered height,
    // distance and a few degrees of rotation; the cameras look at +z.
    const double along = (s - 0.5 * (options.num_stations - 1)) * options.station_spacing;
    const Eigen::Vector3d left_center(along, 0.1 * jitter(rng),
                                      -options.distance + 0.2 * jitter(rng));
    const Eigen::Vector3d angles = 0.05 * Eigen::Vector3d(jitter(rng), jitter(rng), jitter(rng));
    const Eigen::Quaterniond world_from_left_rotation(
        Eigen::AngleAxisd(angles.x(), Eigen::Vector3d::UnitX()) *
        Eigen::AngleAxisd(angles.y(), Eigen::Vector3d::UnitY()) *
        Eigen::AngleAxisd(angles.z(), Eigen::Vector3d::UnitZ()));
    const Rigid3d left_from_world =
        Rigid3d(world_from_left_rotation, left_center).Inverse();
    // The right camera sits `baseline` metres along the left camera's +x.
    const Rigid3d right_from_left(Eigen::Quaterniond::Identity(),
                                  Eigen::Vector3d(-options.baseline, 0, 0));
    char station[16];
    std::snprintf(station, sizeof(station), "%06d", s);
    const std::pair<std::string, Rigid3d> cams[2] = {
        {std::string("left/") + station + ".png", left_from_world},
        {std::string("right/") + station + ".png", right_from_left * left_from_world}};

    for (const auto& [name, cam_from_world] : cams) {
      const Rigid3d world_from_cam = cam_from_world.Inverse();
      const Eigen::Vector3d center = world_from_cam.translation;
      std::vector<uint8_t> rgb(static_cast<size_t>(options.width) * options.height * 3);
      std::normal_distribution<float> pixel_noise(0.f, 1.5f);
      for (int v = 0; v < options.height; ++v) {
        for (int u = 0; u < options.width; ++u) {
          // Pixel centres are at (u + 0.5, v + 0.5) in COLMAP's convention.
          const Eigen::Vector2d xy =
              result.camera.CamFromImg(Eigen::Vector2d(u + 0.5, v + 0.5));
          const Eigen::Vector3d ray = world_from_cam.rotation * xy.homogeneous();
          Eigen::Vector3f color(0.5f, 0.5f, 0.5f);
          double arc = 0, height = 0;
          if (IntersectWall(center, ray, &arc, &height)) {
            color = texture.Sample((arc + kHalfSize) * texels_per_metre,
                                   (height + kHalfSize) * texels_per_metre);
          }
          uint8_t* p = &rgb[3 * (static_cast<size_t>(v) * options.width + u)];
          for (int c = 0; c < 3; ++c) {
            p[c] = static_cast<uint8_t>(
                std::clamp(255.f * color[c] + pixel_noise(rng), 0.f, 255.f));
          }
        }
      }
      WritePng((fs::path(image_path) / name).string(), options.width, options.height, rgb);
      result.views.push_back({name, cam_from_world});
    }
  }
  return result;
}

}  // namespace colmap_lidar
