// colmap_lidar_bench_grid: times the occupancy grid of two scans
// (ScanOccupancyGrid) and the consistency-ratio check of the pair both ways
// (r_c of A's cells in B's grid and of B's cells in A's grid, equation (1)),
// optionally against the plain OctoMap build of the same scans. Times are
// wall-clock medians and minima over the repetitions, in milliseconds; build
// a Release tree for them.
//
// Frames: each grid is built in its own scan's frame (sensor at the origin).
// The pair is checked with the identity motion (scans taken from one place
// or already in a common frame) and, given --b_from_a, with that motion too,
// which maps points of scan A into scan B's frame.
#include <algorithm>
#include <chrono>
#include <iomanip>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "lidar/occupancy_grid.h"
#include "lidar/octomap_grid.h"
#include "lidar/scan_io.h"
#include "tools/cli.h"

namespace {

using colmap_lidar::ComputeConsistencyRatio;
using colmap_lidar::ConsistencyRatio;
using colmap_lidar::OccupancyGrid;

struct Timing {
  double median_ms = 0;
  double min_ms = 0;
};

// Runs `run` `repetitions` times (at least once).
template <typename Function>
Timing Measure(int repetitions, Function&& run) {
  std::vector<double> ms;
  for (int i = 0; i < std::max(1, repetitions); ++i) {
    const auto start = std::chrono::steady_clock::now();
    run();
    const auto stop = std::chrono::steady_clock::now();
    ms.push_back(std::chrono::duration<double, std::milli>(stop - start).count());
  }
  std::sort(ms.begin(), ms.end());
  const size_t n = ms.size();
  return {n % 2 == 1 ? ms[n / 2] : (ms[n / 2 - 1] + ms[n / 2]) / 2, ms.front()};
}

std::string Format(const Timing& t) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(2) << "median " << t.median_ms << " ms, min " << t.min_ms
      << " ms";
  return out.str();
}

std::string Format(const ConsistencyRatio& r) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(4) << r.ratio << " (" << r.confirmed << "/" << r.known
      << ")";
  return out.str();
}

// Both directions of one pair, timed together as the pair check runs them.
void ReportPair(const std::string& label, const OccupancyGrid& a, const OccupancyGrid& b,
                const Eigen::Isometry3d& b_from_a, int repetitions) {
  const Eigen::Isometry3d a_from_b = b_from_a.inverse();
  ConsistencyRatio ab, ba;
  const Timing t = Measure(repetitions, [&] {
    ab = ComputeConsistencyRatio(a, b, b_from_a);
    ba = ComputeConsistencyRatio(b, a, a_from_b);
  });
  std::cout << label << " both ways: " << Format(t) << "; r_c(A->B) " << Format(ab)
            << ", r_c(B->A) " << Format(ba) << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"colmap_lidar_bench_grid: build times of two scans' occupancy grids and the "
               "time of their consistency check both ways"};
  std::string scan_a_path, scan_b_path;
  colmap_lidar::ScanGridOptions options;
  int repetitions = 20;
  std::vector<double> b_from_a_params;
  bool octomap = false;
  app.add_option("--scan_a", scan_a_path, "scan A (.pcd, .ply or KITTI .bin)")->required();
  app.add_option("--scan_b", scan_b_path, "scan B")->required();
  app.add_option("--resolution", options.resolution, "cell side, m")->capture_default_str();
  app.add_option("--max_range", options.max_range, "points farther are ignored, m; 0 = resolution / tan(angular_resolution_deg), "
                 "where one range-image bin spans one cell (11.5 m at 0.1 m cells)")
      ->capture_default_str();
  app.add_option("--angular_resolution_deg", options.angular_resolution_deg,
                 "range-image bin, degrees")
      ->capture_default_str();
  app.add_option("--repetitions", repetitions, "timed runs of each step")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--b_from_a", b_from_a_params,
                 "also check the pair with this motion, A's frame to B's: qw qx qy qz tx ty tz")
      ->expected(7);
  app.add_flag("--octomap", octomap,
               "also build the plain OctoMap grids (once each) and check them both ways");
  if (const auto exit_code = colmap_lidar::ParseCommandLine(app, argc, argv)) return *exit_code;
  std::string error;
  if (!options.Check(&error)) {
    std::cerr << "error: " << error << "\n";
    return 2;
  }
  options.max_range = options.EffectiveMaxRange();
  try {
    const colmap_lidar::PointCloud scan_a = colmap_lidar::ReadScan(scan_a_path);
    const colmap_lidar::PointCloud scan_b = colmap_lidar::ReadScan(scan_b_path);
    std::vector<std::pair<std::string, Eigen::Isometry3d>> motions = {
        {"identity", Eigen::Isometry3d::Identity()}};
    if (!b_from_a_params.empty()) {
      const std::vector<double>& p = b_from_a_params;
      Eigen::Isometry3d b_from_a = Eigen::Isometry3d::Identity();
      b_from_a.linear() =
          Eigen::Quaterniond(p[0], p[1], p[2], p[3]).normalized().toRotationMatrix();
      b_from_a.translation() = Eigen::Vector3d(p[4], p[5], p[6]);
      motions.emplace_back("b_from_a", b_from_a);
    }

    std::cout << "resolution " << options.resolution << " m, max_range " << options.max_range
              << " m, angular_resolution " << options.angular_resolution_deg << " deg, "
              << repetitions << " repetitions\n";
    std::unique_ptr<colmap_lidar::ScanOccupancyGrid> grid_a, grid_b;
    const Timing build_a = Measure(repetitions, [&] {
      grid_a = std::make_unique<colmap_lidar::ScanOccupancyGrid>(scan_a.points, options);
    });
    const Timing build_b = Measure(repetitions, [&] {
      grid_b = std::make_unique<colmap_lidar::ScanOccupancyGrid>(scan_b.points, options);
    });
    std::cout << "scan A " << scan_a_path << ": " << scan_a.size() << " points, "
              << grid_a->NumOccupied() << " occupied cells\n"
              << "scan B " << scan_b_path << ": " << scan_b.size() << " points, "
              << grid_b->NumOccupied() << " occupied cells\n"
              << "build grid A: " << Format(build_a) << "\n"
              << "build grid B: " << Format(build_b) << "\n";
    for (const auto& [label, b_from_a] : motions) {
      ReportPair("pair (" + label + ")", *grid_a, *grid_b, b_from_a, repetitions);
    }

    if (octomap) {
      std::unique_ptr<colmap_lidar::OctomapGrid> octo_a, octo_b;
      const Timing octo_build_a = Measure(1, [&] {
        octo_a = std::make_unique<colmap_lidar::OctomapGrid>(scan_a.points, options.resolution,
                                                             options.max_range);
      });
      const Timing octo_build_b = Measure(1, [&] {
        octo_b = std::make_unique<colmap_lidar::OctomapGrid>(scan_b.points, options.resolution,
                                                             options.max_range);
      });
      std::cout << "octomap build A: " << std::fixed << std::setprecision(1)
                << octo_build_a.median_ms << " ms, " << octo_a->OccupiedCenters().size()
                << " occupied cells\n"
                << "octomap build B: " << octo_build_b.median_ms << " ms, "
                << octo_b->OccupiedCenters().size() << " occupied cells\n";
      for (const auto& [label, b_from_a] : motions) {
        ReportPair("octomap pair (" + label + ")", *octo_a, *octo_b, b_from_a, repetitions);
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
