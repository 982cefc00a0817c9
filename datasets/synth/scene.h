// A procedural building-like world for synthetic datasets: textured
// rectangles (facades, ground, box faces) and vertical cylinders (pillars,
// trees), with decals (identical signs placed at several places).
//
// World frame: metres, z up, ground at z = 0. Every surface point has 2D
// surface coordinates `uv` in metres, on which its texture is laid; the
// texture is a deterministic function of (primitive seed, uv), so every view
// of a surface sees the same pattern (and every decal of one design the same
// sign), and rendering needs no random state.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace colmap_lidar::synth {

// 64-bit mixing (SplitMix64 finaliser) of up to four integers.
uint64_t Hash(uint64_t a, uint64_t b = 0, uint64_t c = 0, uint64_t d = 0);
// Uniform in [0, 1) from a hash.
inline double HashUnit(uint64_t h) { return static_cast<double>(h >> 11) * 0x1.0p-53; }

struct Rectangle {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // corner at uv = (0, 0)
  Eigen::Vector3d axis_u = Eigen::Vector3d::UnitX();  // unit
  Eigen::Vector3d axis_v = Eigen::Vector3d::UnitY();  // unit, orthogonal to axis_u
  double size_u = 1, size_v = 1;
};

struct Cylinder {  // vertical, open
  Eigen::Vector2d center_xy = Eigen::Vector2d::Zero();
  double radius = 0.25;
  double z_min = 0, z_max = 3;
};

// A sign laid over a rectangle: uv box [u0, u0 + width] x [v0, v0 + height]
// of the rectangle shows design `design` instead of the surface texture.
struct Decal {
  double u0 = 0, v0 = 0, width = 1, height = 0.7;
  uint32_t design = 0;
};

struct Hit {
  double t = 0;                // ray parameter (distance for unit directions)
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   // world
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ(); // unit, facing the ray origin
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();      // surface coordinates, metres
  int primitive = -1;
};

struct Primitive {
  enum class Kind { kRectangle, kCylinder } kind = Kind::kRectangle;
  Rectangle rectangle;
  Eigen::Vector3d rectangle_normal = Eigen::Vector3d::UnitZ();  // axis_u x axis_v
  Cylinder cylinder;
  uint64_t texture_seed = 0;
  Eigen::Vector3f base_color{0.5f, 0.5f, 0.5f};
  std::vector<Decal> decals;
  // Bounding sphere, for culling.
  Eigen::Vector3d bound_center = Eigen::Vector3d::Zero();
  double bound_radius = 0;
};

class Scene {
 public:
  explicit Scene(uint64_t seed = 1) : seed_(seed) {}

  // Each returns the index of the new primitive.
  int AddRectangle(const Rectangle& rectangle, const Eigen::Vector3f& base_color);
  int AddCylinder(const Cylinder& cylinder, const Eigen::Vector3f& base_color);
  // An axis-aligned box standing on z = z_min: its four sides and its top.
  void AddBox(const Eigen::Vector3d& min_corner, const Eigen::Vector3d& max_corner,
              const Eigen::Vector3f& base_color);
  void AddDecal(int primitive, const Decal& decal);

  const std::vector<Primitive>& primitives() const { return primitives_; }

  // Indices of the primitives whose bounding sphere comes within `radius` of
  // `center`: the candidates for rays cast from there up to that range.
  std::vector<int> PrimitivesNear(const Eigen::Vector3d& center, double radius) const;

  // Nearest intersection with t in (1e-6, max_t) among `candidates` (all
  // primitives if null). `direction` need not be unit; t is in its units.
  bool Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                 double max_t, const std::vector<int>* candidates, Hit* hit) const;

  // Colour (linear, [0, 1]) of a surface point, filtered for a footprint of
  // `footprint` metres per pixel (details finer than a few pixels fade out).
  Eigen::Vector3f Shade(const Hit& hit, double footprint) const;
  // The decal (sign) at a surface point, or null.
  const Decal* DecalAt(const Hit& hit) const;
  // Reflectance in [0, 1] for LiDAR intensities (mean of the texture colour).
  float Reflectance(const Hit& hit) const;

 private:
  int Add(Primitive primitive);

  uint64_t seed_;
  std::vector<Primitive> primitives_;
};

// Random shapes at every scale from max_cell down to min_cell metres (see
// scene.cc): the texture of surfaces and of sign designs.
Eigen::Vector3f ShapesTexture(uint64_t seed, const Eigen::Vector2d& uv, double footprint,
                              double min_cell, double max_cell,
                              const Eigen::Vector3f& base_color);

}  // namespace colmap_lidar::synth
