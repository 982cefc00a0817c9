#include "sfm/pair_selection.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <ostream>
#include <set>
#include <unordered_map>
#include <unordered_set>

#include <Eigen/Eigenvalues>

#include "base/atomic_file.h"
#include "base/parallel.h"
#include "lidar/cell_key.h"
#include "lidar/scan_io.h"

namespace colmap_lidar {

bool PairSelectionOptions::Check(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!registration.Check(error)) return false;
  if (!(max_view_depth_m > 0 && std::isfinite(max_view_depth_m))) {
    return fail("pair selection max_view_depth_m must be positive");
  }
  if (!(voxel_size > 0 && std::isfinite(voxel_size))) {
    return fail("pair selection voxel_size must be positive");
  }
  if (!(min_overlap > 0 && min_overlap <= 1)) return fail("pair selection min_overlap must be in (0, 1]");
  if (!(margin_deg >= 0 && margin_deg < 45)) return fail("pair selection margin_deg must be in [0, 45)");
  if (!(drift_fraction >= 0 && drift_fraction < 1)) {
    return fail("pair selection drift_fraction must be in [0, 1)");
  }
  if (fallback_neighbours < 0) return fail("pair selection fallback_neighbours must not be negative");
  if (!(max_view_angle_deg > 0 && max_view_angle_deg <= 180)) {
    return fail("pair selection max_view_angle_deg must be in (0, 180]");
  }
  if (!(max_transition_tilt >= 1 && std::isfinite(max_transition_tilt))) {
    return fail("pair selection max_transition_tilt must be at least 1");
  }
  if (!(max_scale_ratio >= 1 && std::isfinite(max_scale_ratio))) {
    return fail("pair selection max_scale_ratio must be at least 1");
  }
  return true;
}

double TransitionTilt(const Eigen::Vector3d& ray_a, const Eigen::Vector3d& ray_b,
                      const Eigen::Vector3d& normal) {
  const double cos_a = ray_a.dot(normal) / ray_a.norm(), cos_b = ray_b.dot(normal) / ray_b.norm();
  if (!(cos_a * cos_b > 0) || std::abs(cos_a) < 0.05 || std::abs(cos_b) < 0.05) {
    return std::numeric_limits<double>::infinity();
  }
  const double t = 1 / std::abs(cos_a), s = 1 / std::abs(cos_b);
  const Eigen::Vector3d along_a = ray_a - ray_a.dot(normal) * normal;
  const Eigen::Vector3d along_b = ray_b - ray_b.dot(normal) * normal;
  const double norms = along_a.norm() * along_b.norm();
  const double cos_phi_sq = norms > 1e-12 ? std::pow(along_a.dot(along_b) / norms, 2) : 1.0;
  const double k = (t / s + s / t) * cos_phi_sq + (t * s + 1 / (t * s)) * (1 - cos_phi_sq);
  return (k + std::sqrt(std::max(0.0, k * k - 4))) / 2;
}

namespace {

// One point per voxel of side `voxel` (the first to land in it).
std::vector<Eigen::Vector3d> Thinned(const std::vector<Eigen::Vector3d>& points, double voxel) {
  std::unordered_set<CellKey, CellKeyHash> taken;
  std::vector<Eigen::Vector3d> thinned;
  for (const Eigen::Vector3d& p : points) {
    const std::optional<CellKey> key = CellKeyOf(p, voxel);
    if (key && taken.insert(*key).second) thinned.push_back(p);
  }
  return thinned;
}

// A camera's field of view in normalised coordinates, from its image's
// border (the extremes of the border pixels, undistorted).
struct ViewBounds {
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0;
};

ViewBounds BoundsOf(const Camera& camera) {
  ViewBounds b{1e9, -1e9, 1e9, -1e9};
  const double w = static_cast<double>(camera.width), h = static_cast<double>(camera.height);
  const int steps = 16;
  for (int k = 0; k <= steps; ++k) {
    const double u = w * k / steps, v = h * k / steps;
    for (const Eigen::Vector2d& pixel : {Eigen::Vector2d(u, 0), Eigen::Vector2d(u, h),
                                         Eigen::Vector2d(0, v), Eigen::Vector2d(w, v)}) {
      const Eigen::Vector2d xy = camera.CamFromImg(pixel);
      if (!xy.allFinite()) continue;
      b.x_min = std::min(b.x_min, xy.x());
      b.x_max = std::max(b.x_max, xy.x());
      b.y_min = std::min(b.y_min, xy.y());
      b.y_max = std::max(b.y_max, xy.y());
    }
  }
  return b;
}

// Whether a point in a camera's frame is in its view, widened by `widen`
// (tangent units at unit depth) and `widen_m` metres at the point's depth.
bool InView(const Eigen::Vector3d& in_cam, const ViewBounds& b, double max_depth, double widen,
            double widen_m) {
  const double z = in_cam.z();
  if (!(z > 0.1) || z > max_depth + widen_m) return false;
  const double t = widen + widen_m / z;
  const double x = in_cam.x() / z, y = in_cam.y() / z;
  return x >= b.x_min - t && x <= b.x_max + t && y >= b.y_min - t && y <= b.y_max + t;
}

// A coarse depth image of a camera's own scan: the nearest return per bin
// of its view, each bin also taking its eight neighbours' (a rotating
// LiDAR's rings leave gaps between them). What the camera sees of another
// camera's surface must lie on or in front of its own surface; a bin with no
// return tells nothing and sees nothing.
class ViewDepth {
 public:
  static constexpr int kBins = 32;
  explicit ViewDepth(const ViewBounds& bounds)
      : bounds_(bounds), depth_(kBins * kBins, std::numeric_limits<double>::infinity()) {}
  void Add(const Eigen::Vector3d& in_cam) {
    const std::optional<std::pair<int, int>> bin = BinOf(in_cam);
    if (!bin) return;
    for (int dv = -1; dv <= 1; ++dv) {
      for (int du = -1; du <= 1; ++du) {
        const int u = bin->first + du, v = bin->second + dv;
        if (u < 0 || v < 0 || u >= kBins || v >= kBins) continue;
        double& d = depth_[static_cast<size_t>(v * kBins + u)];
        d = std::min(d, in_cam.z());
      }
    }
  }
  // The nearest return at the point's bin; infinity outside the view or
  // where the scan has none.
  double NearestAt(const Eigen::Vector3d& in_cam) const {
    const std::optional<std::pair<int, int>> bin = BinOf(in_cam);
    return bin ? depth_[static_cast<size_t>(bin->second * kBins + bin->first)]
               : std::numeric_limits<double>::infinity();
  }

 private:
  std::optional<std::pair<int, int>> BinOf(const Eigen::Vector3d& in_cam) const {
    if (!(in_cam.z() > 0)) return std::nullopt;
    const double u = (in_cam.x() / in_cam.z() - bounds_.x_min) / (bounds_.x_max - bounds_.x_min);
    const double v = (in_cam.y() / in_cam.z() - bounds_.y_min) / (bounds_.y_max - bounds_.y_min);
    if (!(u >= 0 && u < 1 && v >= 0 && v < 1)) return std::nullopt;
    return std::make_pair(static_cast<int>(u * kBins), static_cast<int>(v * kBins));
  }
  ViewBounds bounds_;
  std::vector<double> depth_;
};

// The surface one camera of a placed station sees: voxel centres in the
// frame's world, and the depth of its own scan in its view.
struct CameraView {
  Rigid3d cam_from_world;
  Eigen::Vector3d center_in_world = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> voxels_in_world;
  // Per voxel: the unit normal of the scan's surface in it (world frame),
  // zero where its points are too few or not planar.
  std::vector<Eigen::Vector3d> normals_in_world;
  std::optional<ViewDepth> depth;
};

// The points of one voxel, as the sums a plane fit needs.
struct VoxelMoments {
  int count = 0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum_outer = Eigen::Matrix3d::Zero();
  void Add(const Eigen::Vector3d& p) {
    ++count;
    sum += p;
    sum_outer += p * p.transpose();
  }
  // The unit normal of the points' plane, or zero unless at least 5 points
  // spread in two directions with little thickness (smallest spread below
  // a tenth of the middle one).
  Eigen::Vector3d Normal() const {
    if (count < 5) return Eigen::Vector3d::Zero();
    const Eigen::Vector3d mean = sum / count;
    const Eigen::Matrix3d covariance = sum_outer / count - mean * mean.transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);
    const Eigen::Vector3d values = eigen.eigenvalues();  // ascending
    if (!(values(1) > 0) || values(0) > 0.1 * values(1)) return Eigen::Vector3d::Zero();
    return eigen.eigenvectors().col(0).normalized();
  }
};

}  // namespace

PairSelection SelectStationPairs(const StationSet& stations, const StereoRig& stereo,
                                 const Rigid3d& lidar_from_rig, const PairSelectionOptions& options,
                                 std::ostream* log) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  const size_t n = stations.stations.size();
  PairSelection result;
  result.rig_from_world.assign(n, std::nullopt);
  result.frame.assign(n, -1);

  // The scans, thinned as the registration thins them; empty where unusable.
  // A scan that cannot be read says why in its own slot, so the warnings
  // come in station order whatever the threads.
  std::vector<std::vector<Eigen::Vector3d>> scans(n);
  std::vector<std::string> read_errors(n);
  ParallelFor(n, options.num_threads, [&](size_t s) {
    const Station& station = stations.stations[s];
    if (!station.has_scan()) return;
    try {
      scans[s] = Thinned(ReadScan(station.lidar_path).points, options.registration.voxel_size);
    } catch (const std::exception& e) {
      read_errors[s] = "station " + station.name + ": " + e.what();
    }
  });
  for (const std::string& read_error : read_errors) {
    if (!read_error.empty()) result.warnings.push_back(read_error);
  }

  // 1. The chain, in name order.
  std::vector<std::optional<Rigid3d>> lidar_from_world(n);
  std::vector<double> path_m(n, 0);
  std::optional<size_t> previous;
  Rigid3d previous_motion;  // lidar_previous_from_lidar_current of the last step
  int num_frames = 0;
  for (size_t s = 0; s < n; ++s) {
    const std::string& name = stations.stations[s].name;
    if (scans[s].empty()) {
      result.warnings.push_back("station " + name + ": no usable scan; it is paired with its "
                                "neighbours in name order");
      continue;
    }
    if (previous) {
      const ScanRegistration registered =
          RegisterScans(scans[*previous], scans[s], previous_motion, options.registration);
      if (registered.success) {
        lidar_from_world[s] = registered.target_from_source.Inverse() * *lidar_from_world[*previous];
        result.frame[s] = result.frame[*previous];
        path_m[s] = path_m[*previous] + registered.target_from_source.translation.norm();
        previous_motion = registered.target_from_source;
        previous = s;
        continue;
      }
      result.warnings.push_back("station " + name + ": its scan does not register onto station " +
                                stations.stations[*previous].name + " (" + registered.failure +
                                "); the chain starts again from it, paired with its neighbours "
                                "in name order across the break");
    }
    lidar_from_world[s] = Rigid3d();
    result.frame[s] = num_frames++;
    previous_motion = Rigid3d();
    previous = s;
  }
  const Rigid3d rig_from_lidar = lidar_from_rig.Inverse();
  for (size_t s = 0; s < n; ++s) {
    if (lidar_from_world[s]) result.rig_from_world[s] = rig_from_lidar * *lidar_from_world[s];
  }
  if (log) {
    size_t placed = 0;
    for (const auto& pose : result.rig_from_world) placed += pose ? 1 : 0;
    *log << "pair selection: " << placed << " of " << n << " stations placed by their scans in "
         << num_frames << " frame(s)\n";
  }

  // 2. Each camera's view of its scan's surface.
  const std::array<Rigid3d, 2> cam_from_rig = {Rigid3d(), stereo.right_from_left};
  const std::array<ViewBounds, 2> bounds = {BoundsOf(stereo.left), BoundsOf(stereo.right)};
  std::vector<std::array<CameraView, 2>> views(n);
  ParallelFor(n, options.num_threads, [&](size_t s) {
    if (!result.rig_from_world[s]) return;
    const Rigid3d world_from_lidar = lidar_from_world[s]->Inverse();
    for (int c = 0; c < 2; ++c) {
      CameraView& view = views[s][static_cast<size_t>(c)];
      view.cam_from_world = cam_from_rig[c] * *result.rig_from_world[s];
      view.center_in_world = view.cam_from_world.Inverse().translation;
      const Rigid3d cam_from_lidar = cam_from_rig[c] * rig_from_lidar;
      std::unordered_map<CellKey, size_t, CellKeyHash> seen;  // voxel -> index
      std::vector<VoxelMoments> moments;
      view.depth.emplace(bounds[c]);
      for (const Eigen::Vector3d& p : scans[s]) {
        const Eigen::Vector3d in_cam = cam_from_lidar * p;
        view.depth->Add(in_cam);
        if (!InView(in_cam, bounds[c], options.max_view_depth_m, 0, 0)) continue;
        const Eigen::Vector3d in_world = world_from_lidar * p;
        const std::optional<CellKey> key = CellKeyOf(in_world, options.voxel_size);
        if (!key) continue;
        const auto [it, added] = seen.emplace(*key, moments.size());
        if (added) {
          view.voxels_in_world.push_back(CellCenter(*key, options.voxel_size));
          moments.emplace_back();
        }
        // About the voxel's centre: the sums stay small.
        moments[it->second].Add(in_world - view.voxels_in_world[it->second]);
      }
      view.normals_in_world.reserve(moments.size());
      for (const VoxelMoments& m : moments) view.normals_in_world.push_back(m.Normal());
    }
  });

  // 3. Pairs by overlap, within a frame.
  const double widen = std::tan(options.margin_deg * M_PI / 180);
  // The share of `from`'s voxels that camera `by` sees so that features can
  // match: in its widened view, on or in front of its own scan's surface
  // there (with the voxel's and the drift's slack; nothing where its scan
  // has no return), from distances at most max_scale_ratio apart, and with
  // a transition tilt of at most max_transition_tilt where the voxel's
  // surface has a normal (from directions at most max_view_angle_deg apart
  // where it has none).
  const double min_cos_angle = std::cos(options.max_view_angle_deg * M_PI / 180);
  auto share_seen = [&](const CameraView& from, const CameraView& by, int by_camera,
                        double widen_m) {
    if (from.voxels_in_world.empty()) return 0.0;
    const double slack_m = 2 * options.voxel_size + widen_m;
    size_t count = 0;
    for (size_t v = 0; v < from.voxels_in_world.size(); ++v) {
      const Eigen::Vector3d& x = from.voxels_in_world[v];
      const Eigen::Vector3d in_cam = by.cam_from_world * x;
      if (!InView(in_cam, bounds[by_camera], options.max_view_depth_m, widen, widen_m)) continue;
      const double surface_m = by.depth->NearestAt(in_cam);
      if (!std::isfinite(surface_m) || in_cam.z() > surface_m + slack_m) continue;
      const Eigen::Vector3d from_a = x - from.center_in_world, from_b = x - by.center_in_world;
      const double ratio = from_b.norm() / from_a.norm();
      if (ratio > options.max_scale_ratio || ratio < 1 / options.max_scale_ratio) continue;
      const Eigen::Vector3d& normal = from.normals_in_world[v];
      if (normal.isZero()) {
        count += from_a.dot(from_b) >= min_cos_angle * from_a.norm() * from_b.norm() ? 1 : 0;
      } else {
        count += TransitionTilt(from_a, from_b, normal) <= options.max_transition_tilt ? 1 : 0;
      }
    }
    return static_cast<double>(count) / static_cast<double>(from.voxels_in_world.size());
  };
  std::vector<std::vector<int>> partners(n);
  ParallelFor(n, options.num_threads, [&](size_t i) {
    if (!result.rig_from_world[i]) return;
    const Eigen::Vector3d center_i = result.rig_from_world[i]->Inverse().translation;
    for (size_t j = i + 1; j < n; ++j) {
      if (!result.rig_from_world[j] || result.frame[j] != result.frame[i]) continue;
      const double drift_m = options.drift_fraction * std::abs(path_m[j] - path_m[i]);
      const Eigen::Vector3d center_j = result.rig_from_world[j]->Inverse().translation;
      if ((center_j - center_i).norm() > 2 * options.max_view_depth_m + drift_m) continue;
      bool selected = false;
      for (int a = 0; a < 2 && !selected; ++a) {
        for (int b = 0; b < 2 && !selected; ++b) {
          selected = share_seen(views[i][a], views[j][b], b, drift_m) >= options.min_overlap ||
                     share_seen(views[j][b], views[i][a], a, drift_m) >= options.min_overlap;
        }
      }
      if (selected) partners[i].push_back(static_cast<int>(j));
    }
  });
  std::set<std::pair<int, int>> pairs;
  for (size_t i = 0; i < n; ++i) {
    for (int j : partners[i]) pairs.insert({static_cast<int>(i), j});
  }
  result.num_by_overlap = pairs.size();

  // 4. The fallback: name-order neighbours where the scans cannot tell.
  for (size_t s = 0; s < n; ++s) {
    for (int d = 1; d <= options.fallback_neighbours; ++d) {
      const size_t t = s + static_cast<size_t>(d);
      if (t >= n) break;
      if (result.frame[s] >= 0 && result.frame[s] == result.frame[t]) continue;
      if (pairs.insert({static_cast<int>(s), static_cast<int>(t)}).second) ++result.num_by_fallback;
    }
  }
  // A survey that returns to its start closes its loop between the frame's
  // last and first stations, where the chain has drifted most (by metres on
  // a sparse loop): name-order neighbours across the frame's ends, as if it
  // were a ring.
  std::map<int, std::vector<int>> members;  // frame -> its stations, in name order
  for (size_t s = 0; s < n; ++s) {
    if (result.frame[s] >= 0) members[result.frame[s]].push_back(static_cast<int>(s));
  }
  const int k = options.fallback_neighbours;
  for (const auto& [frame, stations_of_frame] : members) {
    const int size = static_cast<int>(stations_of_frame.size());
    if (size <= 2 * k) continue;  // every pair across the ends is near in name order anyway
    for (int first = 0; first < k; ++first) {
      for (int last = 0; first + last < k; ++last) {
        const std::pair<int, int> pair = {stations_of_frame[static_cast<size_t>(first)],
                                          stations_of_frame[static_cast<size_t>(size - 1 - last)]};
        if (pairs.insert(pair).second) ++result.num_by_fallback;
      }
    }
  }
  result.station_pairs.assign(pairs.begin(), pairs.end());
  if (log) {
    for (const std::string& w : result.warnings) *log << "warning: " << w << "\n";
    const size_t all = n * (n - 1) / 2;
    *log << "pair selection: " << result.station_pairs.size() << " of " << all
         << " station pairs (" << result.num_by_overlap << " by the cameras' overlap, "
         << result.num_by_fallback << " name-order neighbours)\n";
  }
  return result;
}

size_t WriteImagePairs(const std::string& path, const StationSet& stations,
                       const std::map<uint32_t, std::string>& image_names,
                       const PairSelection& selection, bool cross_side_pairs) {
  std::vector<std::pair<std::string, std::string>> lines;
  auto image_of = [&](int s, StationCamera side) -> std::optional<std::string> {
    if (const auto id = stations.stations[static_cast<size_t>(s)].image_id(side)) {
      return image_names.at(*id);
    }
    return std::nullopt;
  };
  auto add = [&lines](const std::optional<std::string>& a, const std::optional<std::string>& b) {
    if (a && b) lines.push_back({*a, *b});
  };
  for (size_t s = 0; s < stations.stations.size(); ++s) {
    add(image_of(static_cast<int>(s), kLeftCamera), image_of(static_cast<int>(s), kRightCamera));
  }
  for (const auto& [i, j] : selection.station_pairs) {
    for (StationCamera side_i : {kLeftCamera, kRightCamera}) {
      for (StationCamera side_j : {kLeftCamera, kRightCamera}) {
        if (side_i == side_j || cross_side_pairs) add(image_of(i, side_i), image_of(j, side_j));
      }
    }
  }
  for (const auto& [a, b] : lines) {
    if (a.find_first_of(" \t\r\n") != std::string::npos ||
        b.find_first_of(" \t\r\n") != std::string::npos) {
      throw std::invalid_argument("image name '" + (a.find(' ') != std::string::npos ? a : b) +
                                  "' holds white space, which COLMAP's match list cannot carry");
    }
  }
  CheckMatchListReplaceable(path);
  WriteFileAtomically(path, "the match list", [&](std::ostream& out) {
    for (const auto& [a, b] : lines) out << a << " " << b << "\n";
  });
  return lines.size();
}

void CheckMatchListReplaceable(const std::string& path) {
  // A match list has no header: every line is two names and one space.
  CheckReplaceable(path, "a match list (NAME1 NAME2 lines)", [](std::istream& in) {
    std::string line;
    while (std::getline(in, line)) {
      const size_t space = line.find(' ');
      if (space == 0 || space == std::string::npos || space + 1 == line.size() ||
          line.find_first_of(" \t\r", space + 1) != std::string::npos) {
        return false;
      }
    }
    return true;
  });
}

}  // namespace colmap_lidar
