// colmap_lidar_synth: writes a synthetic stereo + rotating-LiDAR dataset with
// ground truth (datasets/synth/dataset.h, docs/DATASET_FORMAT.md).
#include <iostream>

#include "tools/cli.h"
#include "datasets/synth/dataset.h"

int main(int argc, char** argv) {
  using colmap_lidar::synth::SynthOptions;
  CLI::App app{"colmap_lidar_synth: a synthetic building-like scene seen by a stereo pair "
               "and a rotating LiDAR from N stations, in colmap-lidar's dataset layout, "
               "with ground truth"};
  SynthOptions options;
  auto& w = options.world;
  std::string output_path, trajectory = "loop";
  bool distortion = false;
  app.add_option("--output_path", output_path, "dataset folder to create")->required();
  app.add_option("--num_stations", w.num_stations, "stations (left + right image + scan)")
      ->capture_default_str();
  app.add_option("--trajectory", trajectory,
                 "loop | corridor | sparse | facade (the loop around a bare building whose "
                 "walls carry a grid of identical panels)")
      ->capture_default_str();
  app.add_option("--seed", w.seed, "random seed (scene, textures, poses, noise)")
      ->capture_default_str();
  app.add_option("--standoff", w.standoff, "distance from the cameras to the facade, m")
      ->capture_default_str();
  app.add_option("--station_spacing", w.station_spacing,
                 "metres between stations; 0 = 1.0 (loop, corridor), 2.2 (sparse) or 1.5 (facade)")
      ->capture_default_str();
  app.add_option("--pose_jitter", w.pose_jitter, "scale of the random pose perturbation")
      ->capture_default_str();
  app.add_option("--num_sign_designs", w.num_sign_designs, "distinct repeated signs (not facade: its panels replace them)")
      ->capture_default_str();
  app.add_option("--sign_instances", w.sign_instances,
                 "places each sign design appears (at most num_stations/4 signs in all)")
      ->capture_default_str();
  app.add_option("--sign_height_spread", w.sign_height_spread,
                 "metres over which the signs' heights spread (repeated windows on different "
                 "floors); 0 = all at 1.8 m")
      ->capture_default_str();
  app.add_option("--panel_spacing", w.panel_spacing,
                 "facade: metres between the centres of the 1.3 m wide panels along a wall; "
                 "0 = 1.5")
      ->capture_default_str();
  app.add_option("--panel_designs", w.panel_designs,
                 "facade: panel designs cycled along each row; 1 = all panels identical")
      ->capture_default_str();
  app.add_option("--width", w.width, "image width, pixels")->capture_default_str();
  app.add_option("--height", w.height, "image height, pixels")->capture_default_str();
  app.add_option("--fov_deg", w.horizontal_fov_deg, "horizontal field of view, degrees")
      ->capture_default_str();
  app.add_option("--baseline", w.baseline, "stereo baseline, m")->capture_default_str();
  app.add_flag("--distortion", distortion, "OPENCV cameras with small lens distortion");
  app.add_option("--image_noise", options.render.noise_sigma, "image noise sigma, grey levels")
      ->capture_default_str();
  app.add_option("--lidar_beams", options.lidar.num_beams, "LiDAR beams")->capture_default_str();
  app.add_option("--lidar_vertical_fov_deg", options.lidar.vertical_fov_deg,
                 "LiDAR vertical field of view of the head, degrees")
      ->capture_default_str();
  app.add_option("--lidar_azimuth_step_deg", options.lidar.azimuth_step_deg,
                 "degrees between firings of the spinning head")
      ->capture_default_str();
  app.add_option("--lidar_motor_steps", options.lidar.num_motor_steps,
                 "head orientations of the sweep motor over 180 degrees")
      ->capture_default_str();
  app.add_option("--lidar_range_noise", options.lidar.range_noise, "range noise sigma, m")
      ->capture_default_str();
  app.add_option("--lidar_max_range", options.lidar.max_range, "maximum range, m")
      ->capture_default_str();
  app.add_option("--lidar_perturbation_m", options.lidar_perturbation_m,
                 "translation error of rig.json's lidar_from_rig (the initial guess), m")
      ->capture_default_str();
  app.add_option("--lidar_perturbation_deg", options.lidar_perturbation_deg,
                 "rotation error of rig.json's lidar_from_rig, degrees")
      ->capture_default_str();
  app.add_option("--num_threads", options.num_threads, "threads, -1 = all cores")
      ->capture_default_str();
  app.add_flag("--overwrite", options.overwrite, "replace an existing dataset folder");
  if (const auto exit_code = colmap_lidar::ParseCommandLine(app, argc, argv)) {
    return *exit_code;
  }
  w.distortion = distortion;
  std::string error;
  try {
    w.trajectory = colmap_lidar::synth::TrajectoryFromName(trajectory);
  } catch (const std::invalid_argument& e) {
    std::cerr << "error: --trajectory: " << e.what() << "\n";
    return 2;
  }
  if (!options.Check(&error)) {
    std::cerr << "error: " << error << "\n";
    return 2;
  }
  try {
    colmap_lidar::synth::WriteSynthDataset(options, output_path, &std::cout);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
