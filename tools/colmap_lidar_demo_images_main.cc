// colmap_lidar_demo_images: renders textured-plane stereo views (see
// demo_images.h) and writes their true poses as a COLMAP text model.
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>

#include "colmap_ext/sparse_model.h"
#include "tools/demo_images.h"

int main(int argc, char** argv) {
  CLI::App app{"colmap_lidar_demo_images: textured-plane stereo images with "
               "known poses, for the interop demo and tests"};
  colmap_lidar::DemoImagesOptions options;
  std::string image_path, ground_truth_path;
  app.add_option("--image_path", image_path, "output folder of left/ and right/ PNGs")
      ->required();
  app.add_option("--ground_truth_path", ground_truth_path,
                 "optional: folder for a COLMAP text model of the true poses");
  app.add_option("--num_stations", options.num_stations, "stereo stations")
      ->capture_default_str();
  app.add_option("--width", options.width, "image width (pixels)")->capture_default_str();
  app.add_option("--height", options.height, "image height (pixels)")->capture_default_str();
  app.add_option("--focal_length", options.focal_length, "focal length (pixels)")
      ->capture_default_str();
  app.add_option("--baseline", options.baseline, "stereo baseline (metres)")
      ->capture_default_str();
  app.add_option("--seed", options.seed, "random seed")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  std::string error;
  if (!options.Check(&error)) {
    std::cerr << "error: " << error << "\n";
    return 2;
  }
  try {
    const colmap_lidar::DemoImages demo = colmap_lidar::WriteDemoImages(options, image_path);
    if (!ground_truth_path.empty()) {
      colmap_lidar::SparseModel model;
      colmap_lidar::Camera left = demo.camera, right = demo.camera;
      left.camera_id = 1;
      right.camera_id = 2;
      model.cameras = {{1, left}, {2, right}};
      uint32_t image_id = 1;
      for (const auto& view : demo.views) {
        colmap_lidar::Image image;
        image.image_id = image_id++;
        image.camera_id = view.name.rfind("left/", 0) == 0 ? 1 : 2;
        image.name = view.name;
        image.cam_from_world = view.cam_from_world;
        model.images[image.image_id] = image;
      }
      colmap_lidar::WriteSparseModel(model, ground_truth_path,
                                     colmap_lidar::ModelFormat::kText);
    }
    // The intrinsics in the form of --ImageReader.camera_params.
    const auto& p = demo.camera.params;
    std::cout << p[0] << "," << p[1] << "," << p[2] << "," << p[3] << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
