// The one triangulator (base/rays.h): exact without noise for two and for
// several rays, the midpoint of the common perpendicular for two skew rays,
// and nothing for a point behind a camera or rays too close to parallel.
#include "base/rays.h"

#include <cmath>

#include <gtest/gtest.h>

namespace colmap_lidar {
namespace {

// A camera at `center` looking at `target` (its z axis towards it).
Rigid3d LookAt(const Eigen::Vector3d& center, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - center).normalized();
  const Eigen::Vector3d x = z.unitOrthogonal();
  Eigen::Matrix3d world_from_cam;
  world_from_cam << x, z.cross(x), z;
  const Eigen::Quaterniond cam_from_world(world_from_cam.transpose());
  return Rigid3d(cam_from_world, -(cam_from_world * center));
}

Ray RayThrough(const Rigid3d& cam_from_world, const Eigen::Vector3d& point) {
  return RayOf(cam_from_world, (cam_from_world * point).normalized());
}

TEST(TriangulateRays, TwoAndSeveralRaysMeetAtTheTruePointWithoutNoise) {
  const Eigen::Vector3d point(0.7, 0.1, -0.4);
  std::vector<Ray> rays;
  for (int k = 0; k < 5; ++k) {
    const Eigen::Vector3d center(3 * std::cos(k), 0.5 * k - 1, 3 * std::sin(k));
    rays.push_back(RayThrough(LookAt(center, Eigen::Vector3d::Zero()), point));
    if (rays.size() < 2) continue;
    const std::optional<Eigen::Vector3d> x = TriangulateRays(rays, 1.0);
    ASSERT_TRUE(x.has_value()) << rays.size() << " rays";
    EXPECT_LT((*x - point).norm(), 1e-9) << rays.size() << " rays";
  }
}

TEST(TriangulateRays, TwoSkewRaysGiveTheMidpointOfTheirCommonPerpendicular) {
  // x axis at z = 0 from (-5, 0, 0) and the y axis at z = 1 from (0, -5, 1):
  // the common perpendicular joins (0, 0, 0) and (0, 0, 1).
  const std::vector<Ray> rays = {{Eigen::Vector3d(-5, 0, 0), Eigen::Vector3d::UnitX()},
                                 {Eigen::Vector3d(0, -5, 1), Eigen::Vector3d::UnitY()}};
  const std::optional<Eigen::Vector3d> x = TriangulateRays(rays, 0.0);
  ASSERT_TRUE(x.has_value());
  EXPECT_LT((*x - Eigen::Vector3d(0, 0, 0.5)).norm(), 1e-12);
}

TEST(TriangulateRays, APointBehindACameraOrTooNarrowAnAngleGivesNothing) {
  const Eigen::Vector3d point(0, 0, 10);
  const Rigid3d a = LookAt(Eigen::Vector3d(-1, 0, 0), point);
  const Rigid3d b = LookAt(Eigen::Vector3d(1, 0, 0), point);
  // About 11.4 degrees between the rays at the point.
  EXPECT_TRUE(TriangulateRays({RayThrough(a, point), RayThrough(b, point)}, 11.0).has_value());
  EXPECT_FALSE(TriangulateRays({RayThrough(a, point), RayThrough(b, point)}, 12.0).has_value());
  // The second ray turned round: the intersection lies behind it.
  Ray backwards = RayThrough(b, point);
  backwards.direction = -backwards.direction;
  EXPECT_FALSE(TriangulateRays({RayThrough(a, point), backwards}, 0.0).has_value());
  // Parallel rays meet nowhere.
  const Ray one{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d::UnitZ()};
  const Ray two{Eigen::Vector3d(1, 0, 0), Eigen::Vector3d::UnitZ()};
  EXPECT_FALSE(TriangulateRays({one, two}, 0.0).has_value());
}

}  // namespace
}  // namespace colmap_lidar
