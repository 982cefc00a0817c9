// colmap_lidar_convert_kitti: converts a KITTI odometry sequence (stereo,
// LiDAR, calibration, ground truth) into the project's dataset layout (see
// kitti_converter.h).
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "tools/cli.h"
#include "datasets/kitti_converter.h"

namespace {

std::string Join(const std::vector<double>& values) {
  std::ostringstream out;
  for (size_t i = 0; i < values.size(); ++i) out << (i ? "," : "") << values[i];
  return out.str();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"colmap_lidar_convert_kitti: KITTI odometry sequence -> dataset "
               "(images/left|right, lidar/, rig.json, ground_truth/)"};
  colmap_lidar::KittiConvertOptions options;
  app.add_option("--kitti_path", options.kitti_path,
                 "KITTI sequence folder (calib.txt, left/, right/, lidar/, ...)")
      ->required();
  app.add_option("--output_path", options.output_path, "dataset folder to write")
      ->required();
  app.add_option("--poses_file", options.poses_file,
                 "ground-truth poses, relative to --kitti_path")
      ->capture_default_str();
  app.add_option("--max_stations", options.max_stations, "convert at most this many frames")
      ->capture_default_str();
  app.add_option("--with_extra_stereo", options.include_extra_stereo,
                 "also convert the stereo-only frames (0 or 1)")
      ->check(CLI::IsMember({"0", "1"}))
      ->capture_default_str();
  app.add_flag("--overwrite", options.overwrite, "replace an existing dataset");
  if (const auto exit_code = colmap_lidar::ParseCommandLine(app, argc, argv)) {
    return *exit_code;
  }
  std::string error;
  if (!options.Check(&error)) {
    std::cerr << "error: " << error << "\n";
    return 2;
  }
  try {
    const colmap_lidar::KittiConvertResult result =
        colmap_lidar::ConvertKittiSequence(options);
    const auto& cameras = result.ground_truth.cameras;
    const auto& right = result.rig.cameras[1].cam_from_rig;
    const std::string& out = options.output_path;
    std::cout << "stations: " << result.num_stations << " (" << result.stations.front()
              << ".." << result.stations.back() << "), " << result.num_scans
              << " with LiDAR\n";
    for (const auto& [camera_id, camera] : cameras) {
      std::cout << "camera " << camera_id << ": " << camera.ModelName() << " "
                << camera.width << "x" << camera.height << " " << Join(camera.params)
                << "\n";
    }
    std::cout << "rig: right_from_left t = " << right.translation.transpose()
              << " (baseline " << right.translation.norm() << " m), lidar_from_rig "
              << result.rig.lidar_from_rig->ToParams().transpose() << "\n";
    std::cout << "images: " << 2 * result.num_stations << " copied to " << out
              << "/images/{left,right}\n";
    std::cout << "lidar: " << result.num_scans << " scans copied to " << out << "/lidar\n";
    std::cout << "ground truth: " << result.ground_truth.images.size()
              << " images written to " << out << "/ground_truth\n";
    std::cout << "rig config: " << out << "/rig.json\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
