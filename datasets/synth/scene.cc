#include "datasets/synth/scene.h"

#include <algorithm>
#include <cmath>

namespace colmap_lidar::synth {
namespace {

uint64_t Mix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

constexpr double kRayEpsilon = 1e-6;
// Signs: a dark frame of this width (metres) around the design.
constexpr double kSignFrame = 0.04;

float Clamp01(double x) { return static_cast<float>(std::clamp(x, 0.0, 1.0)); }

}  // namespace

uint64_t Hash(uint64_t a, uint64_t b, uint64_t c, uint64_t d) {
  return Mix(Mix(Mix(Mix(a) ^ b) ^ c) ^ d);
}

// Each octave divides the surface into square cells of side `cell` (halving
// from max_cell to min_cell); a cell holds, with probability 3/4, one disc,
// rectangle or ring of hashed size, position and colour, kept inside the
// cell. Edges are anti-aliased over the pixel footprint, and an octave fades
// out as its cells shrink below about 8 pixels, so distant surfaces do not
// alias into view-dependent noise. Two 64-bit hashes per octave give all of
// a cell's random numbers, 8 to 16 bits each.
Eigen::Vector3f ShapesTexture(uint64_t seed, const Eigen::Vector2d& uv, double footprint,
                              double min_cell, double max_cell,
                              const Eigen::Vector3f& base_color) {
  footprint = std::max(footprint, 1e-5);
  const double inv_footprint = 1.0 / footprint;
  Eigen::Vector3f color = base_color;
  uint64_t octave = 0;
  for (double cell = max_cell; cell >= min_cell * 0.999; cell *= 0.5, ++octave) {
    const float fade = Clamp01(cell * 0.25 * inv_footprint - 1.0);
    if (fade <= 0.f) break;
    const double ci = std::floor(uv.x() / cell), cj = std::floor(uv.y() / cell);
    const uint64_t h = Mix(seed ^ (octave * 0xD1B54A32D192ED03ull) ^
                           (static_cast<uint64_t>(static_cast<int64_t>(ci)) * 0x8CB92BA72F3D8DD7ull) ^
                           (static_cast<uint64_t>(static_cast<int64_t>(cj)) * 0xABC98388FB8FAC03ull));
    if ((h & 0xFF) < 64) continue;  // a quarter of the cells stay empty
    const uint64_t g = Mix(h);
    auto field = [](uint64_t bits, int shift) {  // 16 bits -> [0, 1)
      return static_cast<double>((bits >> shift) & 0xFFFF) * (1.0 / 65536.0);
    };
    const double half_u = cell * (0.12 + 0.3 * field(h, 8));
    const double half_v = std::min(0.45 * cell, half_u * (0.5 + field(h, 24)));
    const double slack = std::max(0.0, 0.5 * cell - std::max(half_u, half_v));
    const double cu = (ci + 0.5) * cell + slack * (2 * field(h, 40) - 1);
    const double cv = (cj + 0.5) * cell + slack * (2 * field(g, 0) - 1);
    const double du = uv.x() - cu, dv = uv.y() - cv;
    double inside;  // signed distance to the shape's edge, > 0 inside
    switch ((h >> 56) % 3) {
      case 0:  // disc
        inside = half_u - std::sqrt(du * du + dv * dv);
        break;
      case 1:  // rectangle
        inside = std::min(half_u - std::abs(du), half_v - std::abs(dv));
        break;
      default: {  // ring
        const double thickness = 0.35 * half_u;
        inside = 0.5 * thickness -
                 std::abs(std::sqrt(du * du + dv * dv) - (half_u - 0.5 * thickness));
      }
    }
    const float coverage = Clamp01(0.5 + inside * inv_footprint);
    if (coverage <= 0.f) continue;
    const float opacity = 0.7f + 0.3f * static_cast<float>(field(g, 16));
    const Eigen::Vector3f shape_color(static_cast<float>((g >> 32) & 0xFF),
                                      static_cast<float>((g >> 40) & 0xFF),
                                      static_cast<float>((g >> 48) & 0xFF));
    color += (shape_color * (1.f / 255.f) - color) * (opacity * coverage * fade);
  }
  return color;
}

int Scene::Add(Primitive primitive) {
  primitive.texture_seed = Hash(seed_, primitives_.size(), 0x7e57);
  primitives_.push_back(std::move(primitive));
  return static_cast<int>(primitives_.size()) - 1;
}

int Scene::AddRectangle(const Rectangle& rectangle, const Eigen::Vector3f& base_color) {
  Primitive p;
  p.kind = Primitive::Kind::kRectangle;
  p.rectangle = rectangle;
  p.rectangle_normal = rectangle.axis_u.cross(rectangle.axis_v);
  p.base_color = base_color;
  const Eigen::Vector3d diagonal =
      rectangle.size_u * rectangle.axis_u + rectangle.size_v * rectangle.axis_v;
  p.bound_center = rectangle.origin + 0.5 * diagonal;
  p.bound_radius = 0.5 * diagonal.norm();
  return Add(std::move(p));
}

int Scene::AddCylinder(const Cylinder& cylinder, const Eigen::Vector3f& base_color) {
  Primitive p;
  p.kind = Primitive::Kind::kCylinder;
  p.cylinder = cylinder;
  p.base_color = base_color;
  const double half_height = 0.5 * (cylinder.z_max - cylinder.z_min);
  p.bound_center = Eigen::Vector3d(cylinder.center_xy.x(), cylinder.center_xy.y(),
                                   cylinder.z_min + half_height);
  p.bound_radius = std::hypot(cylinder.radius, half_height);
  return Add(std::move(p));
}

void Scene::AddBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                   const Eigen::Vector3f& base_color) {
  const Eigen::Vector3d size = hi - lo;
  const Eigen::Vector3d ex = Eigen::Vector3d::UnitX(), ey = Eigen::Vector3d::UnitY(),
                        ez = Eigen::Vector3d::UnitZ();
  AddRectangle({lo, ex, ez, size.x(), size.z()}, base_color);                          // y = lo
  AddRectangle({Eigen::Vector3d(lo.x(), hi.y(), lo.z()), ex, ez, size.x(), size.z()},  // y = hi
               base_color);
  AddRectangle({lo, ey, ez, size.y(), size.z()}, base_color);                          // x = lo
  AddRectangle({Eigen::Vector3d(hi.x(), lo.y(), lo.z()), ey, ez, size.y(), size.z()},  // x = hi
               base_color);
  AddRectangle({Eigen::Vector3d(lo.x(), lo.y(), hi.z()), ex, ey, size.x(), size.y()},  // top
               base_color);
}

void Scene::AddDecal(int primitive, const Decal& decal) {
  primitives_.at(static_cast<size_t>(primitive)).decals.push_back(decal);
}

std::vector<int> Scene::PrimitivesNear(const Eigen::Vector3d& center, double radius) const {
  std::vector<int> near;
  for (size_t i = 0; i < primitives_.size(); ++i) {
    const Primitive& p = primitives_[i];
    if ((p.bound_center - center).norm() <= radius + p.bound_radius) {
      near.push_back(static_cast<int>(i));
    }
  }
  return near;
}

bool Scene::Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction,
                      double max_t, const std::vector<int>* candidates, Hit* hit) const {
  bool found = false;
  double best = max_t;
  auto test = [&](int index) {
    const Primitive& p = primitives_[static_cast<size_t>(index)];
    if (p.kind == Primitive::Kind::kRectangle) {
      const Rectangle& r = p.rectangle;
      const Eigen::Vector3d& normal = p.rectangle_normal;
      const double denom = normal.dot(direction);
      if (std::abs(denom) < 1e-12) return;
      const double t = normal.dot(r.origin - origin) / denom;
      if (t <= kRayEpsilon || t >= best) return;
      const Eigen::Vector3d point = origin + t * direction;
      const Eigen::Vector3d local = point - r.origin;
      const double u = local.dot(r.axis_u), v = local.dot(r.axis_v);
      if (u < 0 || v < 0 || u > r.size_u || v > r.size_v) return;
      best = t;
      found = true;
      hit->t = t;
      hit->point = point;
      hit->normal = denom > 0 ? -normal : normal;
      hit->uv = Eigen::Vector2d(u, v);
      hit->primitive = index;
    } else {
      // |o_xy + t d_xy - c|^2 = r^2, a quadratic in t.
      const Cylinder& c = p.cylinder;
      const Eigen::Vector2d o = origin.head<2>() - c.center_xy;
      const Eigen::Vector2d d = direction.head<2>();
      const double a = d.squaredNorm();
      if (a < 1e-18) return;
      const double b = 2 * o.dot(d), cc = o.squaredNorm() - c.radius * c.radius;
      const double disc = b * b - 4 * a * cc;
      if (disc < 0) return;
      const double root = std::sqrt(disc);
      for (const double t : {(-b - root) / (2 * a), (-b + root) / (2 * a)}) {
        if (t <= kRayEpsilon || t >= best) continue;
        const Eigen::Vector3d point = origin + t * direction;
        if (point.z() < c.z_min || point.z() > c.z_max) continue;
        const Eigen::Vector2d radial = (point.head<2>() - c.center_xy) / c.radius;
        Eigen::Vector3d normal(radial.x(), radial.y(), 0);
        if (normal.dot(direction) > 0) normal = -normal;
        best = t;
        found = true;
        hit->t = t;
        hit->point = point;
        hit->normal = normal;
        hit->uv = Eigen::Vector2d(c.radius * std::atan2(radial.y(), radial.x()), point.z());
        hit->primitive = index;
        break;
      }
    }
  };
  if (candidates != nullptr) {
    for (int index : *candidates) test(index);
  } else {
    for (size_t i = 0; i < primitives_.size(); ++i) test(static_cast<int>(i));
  }
  return found;
}

Eigen::Vector3f Scene::Shade(const Hit& hit, double footprint) const {
  const Primitive& p = primitives_.at(static_cast<size_t>(hit.primitive));
  Eigen::Vector3f albedo;
  if (const Decal* decal = DecalAt(hit); decal != nullptr) {
    const Eigen::Vector2d local(hit.uv.x() - decal->u0, hit.uv.y() - decal->v0);
    const double edge = std::min({local.x(), local.y(), decal->width - local.x(),
                                  decal->height - local.y()});
    if (edge < kSignFrame) {
      albedo = Eigen::Vector3f(0.08f, 0.08f, 0.1f);
    } else {
      // The same design everywhere: the texture depends on the design only.
      albedo = ShapesTexture(Hash(seed_, 0x5167, decal->design), local, footprint, 0.03, 0.4,
                             Eigen::Vector3f(0.92f, 0.92f, 0.88f));
    }
  } else {
    albedo = ShapesTexture(p.texture_seed, hit.uv, footprint, 0.03, 1.6, p.base_color);
  }
  // Fixed sun and sky: the shading depends on the surface only, not the view.
  static const Eigen::Vector3d kSun = Eigen::Vector3d(0.3, 0.5, 0.8).normalized();
  const float light = 0.55f + 0.45f * static_cast<float>(std::abs(hit.normal.dot(kSun)));
  return albedo * light;
}

const Decal* Scene::DecalAt(const Hit& hit) const {
  for (const Decal& d : primitives_.at(static_cast<size_t>(hit.primitive)).decals) {
    if (hit.uv.x() >= d.u0 && hit.uv.x() <= d.u0 + d.width && hit.uv.y() >= d.v0 &&
        hit.uv.y() <= d.v0 + d.height) {
      return &d;
    }
  }
  return nullptr;
}

float Scene::Reflectance(const Hit& hit) const {
  return Shade(hit, 0.05).mean();
}

}  // namespace colmap_lidar::synth
