#include "tests/scan_scenes.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <utility>

#include <Eigen/Geometry>

namespace colmap_lidar::test {
namespace {

// Distance in the floor plane from the point (0, 0) to the box's footprint.
double FootprintDistance(const Box& box) {
  const Eigen::Vector2d nearest = Eigen::Vector2d::Zero().cwiseMax(box.lo.head<2>()).cwiseMin(
      box.hi.head<2>());
  return nearest.norm();
}

// The unit direction of ring r of `rings` and shot a of `azimuths`.
Eigen::Vector3d BeamDirection(int r, int rings, int a, int azimuths) {
  const double elevation = (-15 + 30.0 * r / (rings - 1)) * M_PI / 180;
  const double azimuth = 2 * M_PI * a / azimuths;
  return Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                         std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
}

}  // namespace

bool RayThroughBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Box& box,
                   double* near, double* far) {
  *near = -std::numeric_limits<double>::infinity();
  *far = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12) {
      if (o[a] < box.lo[a] || o[a] > box.hi[a]) return false;
      continue;
    }
    double t1 = (box.lo[a] - o[a]) / d[a], t2 = (box.hi[a] - o[a]) / d[a];
    if (t1 > t2) std::swap(t1, t2);
    *near = std::max(*near, t1);
    *far = std::min(*far, t2);
  }
  return *near <= *far;
}

namespace {

// Each beam's nearest return: where it leaves `room` (when given: the
// sensor is inside) or enters one of `solids`, within max_range.
std::vector<Eigen::Vector3d> Cast(const Box* room, const std::vector<Box>& solids,
                                  const Rigid3d& world_from_sensor, int rings, int azimuths,
                                  double max_range, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0, noise);
  const Eigen::Vector3d origin = world_from_sensor.translation;
  std::vector<Eigen::Vector3d> points;
  for (int r = 0; r < rings; ++r) {
    for (int a = 0; a < azimuths; ++a) {
      const Eigen::Vector3d in_sensor = BeamDirection(r, rings, a, azimuths);
      const Eigen::Vector3d d = world_from_sensor.rotation * in_sensor;
      double near = 0, range = std::numeric_limits<double>::infinity();
      if (room && !RayThroughBox(origin, d, *room, &near, &range)) continue;  // leaves the room
      for (const Box& solid : solids) {
        double enter = 0, leave = 0;
        if (RayThroughBox(origin, d, solid, &enter, &leave) && enter > 0) {
          range = std::min(range, enter);
        }
      }
      if (range <= max_range) points.push_back((range + gauss(rng)) * in_sensor);
    }
  }
  return points;
}

}  // namespace

Scene RandomRoom(unsigned seed) {
  std::mt19937 rng(seed);
  auto uniform = [&rng](double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(rng);
  };
  const double length = uniform(24, 34), width = uniform(12, 18), height = uniform(3, 4.5);
  const Eigen::Vector3d lo(-length / 2 + uniform(-4, 4), -width / 2 + uniform(-2, 2), 0);
  Scene scene{{lo, lo + Eigen::Vector3d(length, width, height)}, {}};
  while (scene.solids.size() < 13) {
    const bool pillar = scene.solids.size() < 5;
    const Eigen::Vector3d size = pillar ? Eigen::Vector3d(0.6, 0.6, height)
                                        : Eigen::Vector3d(uniform(0.6, 2), uniform(0.6, 2),
                                                          uniform(0.5, 1.8));
    const Eigen::Vector3d corner(uniform(scene.room.lo.x() + 0.5, scene.room.hi.x() - 0.5 - size.x()),
                                 uniform(scene.room.lo.y() + 0.5, scene.room.hi.y() - 0.5 - size.y()),
                                 0);
    const Box box{corner, corner + size};
    if (FootprintDistance(box) > 4) scene.solids.push_back(box);
  }
  return scene;
}

std::vector<Eigen::Vector3d> ScanOf(const Scene& scene, const Rigid3d& world_from_sensor,
                                    int rings, int azimuths, double max_range, double noise,
                                    unsigned seed) {
  return Cast(&scene.room, scene.solids, world_from_sensor, rings, azimuths, max_range, noise,
              seed);
}

std::vector<Eigen::Vector3d> ScanOfSolids(const std::vector<Box>& solids,
                                          const Rigid3d& world_from_sensor, int rings,
                                          int azimuths, double max_range, double noise,
                                          unsigned seed) {
  return Cast(nullptr, solids, world_from_sensor, rings, azimuths, max_range, noise, seed);
}

Rigid3d Pose(double yaw_deg, double roll_deg, double pitch_deg, const Eigen::Vector3d& t) {
  const double deg = M_PI / 180;
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(yaw_deg * deg, Eigen::Vector3d::UnitZ()) *
                                    Eigen::AngleAxisd(pitch_deg * deg, Eigen::Vector3d::UnitY()) *
                                    Eigen::AngleAxisd(roll_deg * deg, Eigen::Vector3d::UnitX())),
                 t);
}


}  // namespace colmap_lidar::test
