#include "datasets/synth/world.h"

#include <cmath>
#include <random>
#include <stdexcept>

namespace colmap_lidar::synth {
namespace {

constexpr double kCameraHeight = 1.5;  // metres above the ground

double Deg(double deg) { return deg * M_PI / 180.0; }

// A point of the path and the horizontal direction the cameras face there.
struct PathPose {
  Eigen::Vector2d position;
  Eigen::Vector2d facing;  // unit
};

// A straight facade in the scene: a vertical rectangle, its length, and the
// horizontal normal that faces the path.
struct Facade {
  int primitive = -1;
  Eigen::Vector2d start, direction;  // along u
  double length = 0;
};

// The loop: a rounded rectangle at `standoff` around the building
// [-w/2, w/2] x [-d/2, d/2], walked counter-clockwise, the cameras facing the
// building (on the arcs, its corner).
PathPose LoopPose(double s, double w, double d, double standoff) {
  const double arc = 0.5 * M_PI * standoff;
  const double sides[4] = {w, d, w, d};
  // Corners and outward normals of the sides, in walking order.
  const Eigen::Vector2d start_corner[4] = {{-w / 2, -d / 2}, {w / 2, -d / 2},
                                           {w / 2, d / 2}, {-w / 2, d / 2}};
  const Eigen::Vector2d along[4] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}};
  const Eigen::Vector2d outward[4] = {{0, -1}, {1, 0}, {0, 1}, {-1, 0}};
  for (int k = 0;; k = (k + 1) % 4) {
    if (s <= sides[k]) {
      return {start_corner[k] + s * along[k] + standoff * outward[k], -outward[k]};
    }
    s -= sides[k];
    const Eigen::Vector2d corner = start_corner[(k + 1) % 4];
    if (s <= arc) {
      const double angle = std::atan2(outward[k].y(), outward[k].x()) + s / standoff;
      const Eigen::Vector2d radial(std::cos(angle), std::sin(angle));
      return {corner + standoff * radial, -radial};
    }
    s -= arc;
  }
}

Eigen::Vector3f Color(std::mt19937& rng, float lo, float hi) {
  std::uniform_real_distribution<float> u(lo, hi);
  return Eigen::Vector3f(u(rng), u(rng), u(rng));
}

// Pillars in front of and boxes against a facade, every few metres.
void DecorateFacade(const Facade& f, double height, std::mt19937& rng, Scene* scene) {
  std::uniform_real_distribution<double> u(0, 1);
  const Eigen::Vector2d normal(-f.direction.y(), f.direction.x());  // towards the path
  for (double s = 2.0 + 2 * u(rng); s < f.length - 1.0; s += 4.0 + 1.5 * u(rng)) {
    Cylinder pillar;
    pillar.radius = 0.18 + 0.12 * u(rng);
    pillar.center_xy = f.start + s * f.direction + (0.6 + 0.4 * u(rng)) * normal;
    pillar.z_min = 0;
    pillar.z_max = height * (0.5 + 0.5 * u(rng));
    scene->AddCylinder(pillar, Color(rng, 0.3f, 0.7f));
  }
  for (double s = 1.0 + 3 * u(rng); s < f.length - 2.0; s += 5.0 + 3 * u(rng)) {
    const double width = 0.5 + 0.7 * u(rng), depth = 0.4 + 0.4 * u(rng);
    const Eigen::Vector2d a = f.start + s * f.direction;
    const Eigen::Vector2d b = a + width * f.direction + depth * normal;
    scene->AddBox(Eigen::Vector3d(std::min(a.x(), b.x()), std::min(a.y(), b.y()), 0),
                  Eigen::Vector3d(std::max(a.x(), b.x()), std::max(a.y(), b.y()),
                                  0.4 + 0.8 * u(rng)),
                  Color(rng, 0.2f, 0.8f));
  }
}

int AddFacade(const Eigen::Vector2d& start, const Eigen::Vector2d& end, double height,
              std::mt19937& rng, Scene* scene, std::vector<Facade>* facades) {
  Facade f;
  f.start = start;
  f.length = (end - start).norm();
  f.direction = (end - start) / f.length;
  Rectangle r;
  r.origin = Eigen::Vector3d(start.x(), start.y(), 0);
  r.axis_u = Eigen::Vector3d(f.direction.x(), f.direction.y(), 0);
  r.axis_v = Eigen::Vector3d::UnitZ();
  r.size_u = f.length;
  r.size_v = height;
  f.primitive = scene->AddRectangle(r, Color(rng, 0.35f, 0.75f));
  facades->push_back(f);
  return f.primitive;
}

// world_from_cam for a camera at `position` facing `facing` (horizontal),
// turned by yaw (about z), pitched up and rolled (about its axis).
Rigid3d RigFromWorld(const Eigen::Vector3d& position, const Eigen::Vector2d& facing,
                     double yaw, double pitch, double roll) {
  const Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d forward =
      Eigen::AngleAxisd(yaw, up) * Eigen::Vector3d(facing.x(), facing.y(), 0);
  const Eigen::Vector3d level_right = forward.cross(up).normalized();
  forward = Eigen::AngleAxisd(-pitch, level_right) * forward;  // positive pitch looks up
  Eigen::Vector3d right = forward.cross(up).normalized();
  right = Eigen::AngleAxisd(roll, forward) * right;
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << right, down, forward;  // camera x right, y down, z forward
  return Rigid3d(Eigen::Quaterniond(world_from_cam).normalized(), position).Inverse();
}

}  // namespace

std::string TrajectoryName(Trajectory trajectory) {
  switch (trajectory) {
    case Trajectory::kLoop: return "loop";
    case Trajectory::kCorridor: return "corridor";
    case Trajectory::kSparse: return "sparse";
    case Trajectory::kFacade: return "facade";
  }
  return "unknown";
}

Trajectory TrajectoryFromName(const std::string& name) {
  if (name == "loop") return Trajectory::kLoop;
  if (name == "corridor") return Trajectory::kCorridor;
  if (name == "sparse") return Trajectory::kSparse;
  if (name == "facade") return Trajectory::kFacade;
  throw std::invalid_argument("unknown trajectory '" + name +
                              "' (choose loop, corridor, sparse or facade)");
}

double WorldOptions::SpacingOrDefault() const {
  if (station_spacing > 0) return station_spacing;
  if (trajectory == Trajectory::kSparse) return 2.2;
  return trajectory == Trajectory::kFacade ? 1.5 : 1.0;
}

double WorldOptions::PanelSpacingOrDefault() const {
  return panel_spacing > 0 ? panel_spacing : 1.5;
}

bool WorldOptions::Check(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (num_stations < 1 || num_stations > 100000) {
    return fail("num_stations must be between 1 and 100000, got " + std::to_string(num_stations));
  }
  if (!(standoff >= 1.0 && standoff <= 50.0)) return fail("standoff must be in [1, 50] m");
  if (!(station_spacing >= 0)) return fail("station_spacing must not be negative");
  if (!(pose_jitter >= 0 && pose_jitter <= 5)) return fail("pose_jitter must be in [0, 5]");
  if (!(sign_height_spread >= 0 && sign_height_spread <= 1)) {
    return fail("sign_height_spread must be in [0, 1] m");
  }
  if (!(panel_spacing == 0 || (panel_spacing >= kPanelWidth + 0.1 && panel_spacing <= 10))) {
    return fail("panel_spacing must be 0 (default) or in [1.4, 10] m");
  }
  if (panel_designs < 1 || panel_designs > 16) return fail("panel_designs must be in [1, 16]");
  if (num_sign_designs < 0 || sign_instances < 0) {
    return fail("num_sign_designs and sign_instances must not be negative");
  }
  if (width < 64 || height < 64 || width > 8192 || height > 8192) {
    return fail("width and height must be in [64, 8192] pixels");
  }
  if (!(horizontal_fov_deg >= 10 && horizontal_fov_deg <= 120)) {
    return fail("horizontal_fov_deg must be in [10, 120]");
  }
  if (!(baseline > 0 && baseline <= 5)) {
    return fail("baseline must be positive (and at most 5 m), got " + std::to_string(baseline));
  }
  return true;
}

World BuildWorld(const WorldOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  World world;
  world.scene = Scene(Hash(options.seed, 0x5ce7e));
  Scene& scene = world.scene;
  std::mt19937 rng(static_cast<uint32_t>(Hash(options.seed, 0xb01d)));
  std::uniform_real_distribution<double> unit(0, 1);
  const int n = options.num_stations;
  const double d = options.standoff;
  world.spacing = options.SpacingOrDefault();

  // Rig: pinhole (or mildly distorted) cameras of the given field of view.
  const double focal = 0.5 * options.width / std::tan(0.5 * Deg(options.horizontal_fov_deg));
  for (Camera* camera : {&world.left_camera, &world.right_camera}) {
    *camera = Camera::FromFocalLength(
        options.distortion ? CameraModelId::kOpenCV : CameraModelId::kPinhole, focal,
        static_cast<uint64_t>(options.width), static_cast<uint64_t>(options.height));
    if (options.distortion) {
      camera->params = {focal, focal, 0.5 * options.width, 0.5 * options.height,
                        -0.04, 0.01, 5e-4, -5e-4};
    }
  }
  world.left_camera.camera_id = 1;
  world.right_camera.camera_id = 2;
  // The right camera a baseline to the right, turned by 0.3 degrees, as a
  // real, slightly imperfect stereo mount.
  world.right_from_left =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(Deg(0.3), Eigen::Vector3d::UnitY())),
              Eigen::Vector3d::Zero());
  world.right_from_left.translation =
      -(world.right_from_left.rotation * Eigen::Vector3d(options.baseline, 0, 0));
  // LiDAR (x forward, y left, z up) 0.25 m above the middle of the pair,
  // tilted 3 degrees: lidar_from_rig maps the rig's z (forward) to about x.
  Eigen::Matrix3d lidar_from_cam;
  lidar_from_cam << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  const Eigen::Quaterniond lidar_rotation(
      Eigen::AngleAxisd(Deg(3), Eigen::Vector3d::UnitY()) * Eigen::Quaterniond(lidar_from_cam));
  const Eigen::Vector3d lidar_in_rig(0.5 * options.baseline, -0.25, 0.05);
  world.lidar_from_rig = Rigid3d(lidar_rotation.normalized(),
                                 -(lidar_rotation.normalized() * lidar_in_rig));

  // Scene and path.
  std::vector<Facade> facades;
  std::vector<PathPose> path(n);
  double ground_extent = 0;
  if (options.trajectory == Trajectory::kCorridor) {
    const double length = (n - 1) * world.spacing;
    const double height = 5.0;
    AddFacade({length + 8, d}, {-8, d}, height, rng, &scene, &facades);  // faced wall
    AddFacade({-8, -2.5}, {length + 8, -2.5}, height, rng, &scene, &facades);  // behind
    DecorateFacade(facades[0], height, rng, &scene);
    for (int k = 0; k < n; ++k) path[k] = {Eigen::Vector2d(k * world.spacing, 0), {0, 1}};
    ground_extent = length + 30;
  } else {
    // Building size from the path length n * spacing, at least 6 x 4 m.
    const double perimeter = n * world.spacing;
    double sum = std::max(10.0, 0.5 * (perimeter - 2 * M_PI * d));
    const double w = 0.6 * sum, dd = 0.4 * sum;
    const double true_perimeter = 2 * (w + dd) + 2 * M_PI * d;
    world.spacing = true_perimeter / n;
    const double height = 8.0;
    const Eigen::Vector2d c[4] = {{-w / 2, -dd / 2}, {w / 2, -dd / 2}, {w / 2, dd / 2},
                                  {-w / 2, dd / 2}};
    for (int k = 0; k < 4; ++k) {
      // Facades run clockwise seen from above, so that u runs left to right
      // for a camera outside looking in.
      AddFacade(c[(k + 1) % 4], c[k], height, rng, &scene, &facades);
    }
    if (options.trajectory == Trajectory::kFacade) {
      // Bare walls with a regular grid of panels: the columns centred on
      // each wall, constant spacing, rows at fixed heights. Nothing in front
      // of the walls and no trees: a shift along a wall changes only what
      // the gaps between the panels show.
      const double spacing = options.PanelSpacingOrDefault();
      for (const Facade& f : facades) {
        const int columns =
            1 + static_cast<int>(std::floor((f.length - 0.3 - kPanelWidth) / spacing));
        const double u_first = 0.5 * (f.length - (columns - 1) * spacing - kPanelWidth);
        for (double v0 = kPanelFirstRow; v0 + kPanelHeight <= height; v0 += kPanelRowPitch) {
          for (int c = 0; c < columns; ++c) {
            Decal panel;
            panel.u0 = u_first + c * spacing;
            panel.v0 = v0;
            panel.width = kPanelWidth;
            panel.height = kPanelHeight;
            panel.design = static_cast<uint32_t>(c % options.panel_designs);
            scene.AddDecal(f.primitive, panel);
          }
        }
      }
    } else {
      for (const Facade& f : facades) DecorateFacade(f, height, rng, &scene);
      // Trees outside the path, for the LiDAR and the background.
      for (double s = 0; s < true_perimeter; s += 6 + 4 * unit(rng)) {
        const PathPose p = LoopPose(s, w, dd, d + 3.0 + 2 * unit(rng));
        Cylinder tree;
        tree.center_xy = p.position;
        tree.radius = 0.2 + 0.2 * unit(rng);
        tree.z_max = 4 + 2 * unit(rng);
        scene.AddCylinder(tree, Color(rng, 0.2f, 0.5f));
      }
    }
    for (int k = 0; k < n; ++k) path[k] = LoopPose(k * world.spacing, w, dd, d);
    ground_extent = std::max(w, dd) / 2 + d + 30;
  }
  for (const Facade& f : facades) world.walls.push_back(f.primitive);
  Rectangle ground;
  ground.origin = Eigen::Vector3d(-ground_extent, -ground_extent, 0);
  ground.axis_u = Eigen::Vector3d::UnitX();
  ground.axis_v = Eigen::Vector3d::UnitY();
  ground.size_u = ground.size_v = 2 * ground_extent;
  if (options.trajectory == Trajectory::kCorridor) ground.origin.x() = -30;
  scene.AddRectangle(ground, Eigen::Vector3f(0.45f, 0.42f, 0.4f));

  // Stations: the path with jittered distance, height and orientation.
  for (int k = 0; k < n; ++k) {
    std::mt19937 jitter_rng(static_cast<uint32_t>(Hash(options.seed, 0x57a7, k)));
    std::uniform_real_distribution<double> j(-1, 1);
    const double a = options.pose_jitter;
    const Eigen::Vector2d offset = (0.15 * a * j(jitter_rng)) * path[k].facing;
    const Eigen::Vector3d position(path[k].position.x() + offset.x(),
                                   path[k].position.y() + offset.y(),
                                   kCameraHeight + 0.1 * a * j(jitter_rng));
    const double yaw = Deg(4 * a * j(jitter_rng));
    const double pitch = Deg(5 + 3 * a * j(jitter_rng));
    const double roll = Deg(2 * a * j(jitter_rng));
    char name[16];
    std::snprintf(name, sizeof(name), "%06d", k);
    world.stations.push_back({name, RigFromWorld(position, path[k].facing, yaw, pitch, roll)});
  }

  // Repeated signs: identical designs on the facade in front of stations
  // spread along the path, at least 4 stations apart.
  const int num_signs = options.num_sign_designs == 0 || options.trajectory == Trajectory::kFacade
                            ? 0
                            : std::min(options.num_sign_designs * options.sign_instances, n / 4);
  for (int s = 0; s < num_signs; ++s) {
    const int k = static_cast<int>((s + 0.5) * n / num_signs);
    const Eigen::Vector3d origin(path[k].position.x(), path[k].position.y(), 1.8);
    const Eigen::Vector3d direction(path[k].facing.x(), path[k].facing.y(), 0);
    std::vector<int> walls;
    for (const Facade& f : facades) walls.push_back(f.primitive);
    Hit hit;
    if (!scene.Intersect(origin, direction, 100, &walls, &hit)) continue;
    Decal decal;
    decal.width = 1.2;
    decal.height = 0.8;
    decal.u0 = hit.uv.x() - 0.5 * decal.width + 0.3 * (2 * unit(rng) - 1);
    // Its own hash, so that the rest of the world does not depend on the spread.
    const double height_offset =
        options.sign_height_spread * (HashUnit(Hash(options.seed, 0x5167, s)) - 0.5);
    decal.v0 = 1.8 + height_offset - 0.5 * decal.height;
    decal.design = static_cast<uint32_t>(s % options.num_sign_designs);
    scene.AddDecal(hit.primitive, decal);
    world.sign_stations.push_back(k);
  }
  return world;
}

}  // namespace colmap_lidar::synth
