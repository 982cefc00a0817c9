// Scenes of boxes and the scans a spinning LiDAR takes of them, for the
// tests of the scan registration and the LiDAR backbone.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "base/rigid3.h"

namespace colmap_lidar::test {

// An axis-aligned box, world frame, metres.
struct Box {
  Eigen::Vector3d lo, hi;
};

// A room (the inside of `room`: floor, ceiling, four walls) with solid
// boxes in it (pillars, crates). The walls constrain x, y and yaw, floor and
// ceiling z, roll and pitch; the solids break the room's symmetries.
struct Scene {
  Box room;
  std::vector<Box> solids;
};

// The ray o + t d (d unit) against the box's slabs: the interval [near, far]
// of t inside it, or false if it misses.
bool RayThroughBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Box& box,
                   double* near, double* far);

// A random room of 24-34 m x 12-18 m x 3-4.5 m, off-centre around the
// vertical axis through the world origin, with 5 pillars (0.6 m square,
// floor to ceiling) and 8 crates (0.6-2 m wide, 0.5-1.8 m high) on the floor;
// none within 4 m of that axis, where the sensors stand.
Scene RandomRoom(unsigned seed);

// A spinning multi-beam LiDAR at world_from_sensor: `rings` beams evenly from
// -15 to +15 degrees of elevation, `azimuths` shots per turn, returns within
// max_range only, Gaussian range noise of `noise` metres. Points in the
// sensor's frame. In a room (`scene.room` holds the sensor) a ray that
// leaves the room returns nothing.
std::vector<Eigen::Vector3d> ScanOf(const Scene& scene, const Rigid3d& world_from_sensor,
                                    int rings, int azimuths, double max_range, double noise,
                                    unsigned seed);

// The same LiDAR outdoors: each ray returns from the nearest of `solids`
// (the sensor outside all of them) within max_range.
std::vector<Eigen::Vector3d> ScanOfSolids(const std::vector<Box>& solids,
                                          const Rigid3d& world_from_sensor, int rings,
                                          int azimuths, double max_range, double noise,
                                          unsigned seed);

// Yaw about z, then pitch about y, then roll about x (degrees), and t.
Rigid3d Pose(double yaw_deg, double roll_deg, double pitch_deg, const Eigen::Vector3d& t);

}  // namespace colmap_lidar::test
