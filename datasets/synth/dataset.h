// Writes a synthetic dataset in the project's input layout
// (docs/DATASET_FORMAT.md):
//   DATASET/images/left/<station>.png, images/right/<station>.png
//   DATASET/lidar/<station>.pcd       scan in the LiDAR frame
//   DATASET/rig.json                  calibration; the LiDAR extrinsic perturbed
//   DATASET/ground_truth/             cameras.txt, images.txt, points3D.txt (empty),
//                                     rig.json (true calibration), overlap.csv,
//                                     synth.json (the options, the stations facing
//                                     a sign, the sign designs each station sees)
// Deterministic: the same options give byte-identical files, whatever the
// number of threads.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "datasets/synth/render.h"
#include "datasets/synth/world.h"

namespace colmap_lidar::synth {

struct SynthOptions {
  WorldOptions world;
  RenderOptions render;
  LidarOptions lidar;
  double lidar_perturbation_m = 0.05;    // rig.json's extrinsic: translation error
  double lidar_perturbation_deg = 2.0;   // and rotation error against the truth
  int num_threads = -1;                  // -1 = all cores
  bool overwrite = false;                // replace an existing dataset folder
  bool Check(std::string* error) const;
};

struct SynthSummary {
  int num_stations = 0;
  int num_images = 0;
  int num_scans = 0;
  size_t num_lidar_points = 0;
  double station_spacing = 0;       // metres, as used
  std::vector<int> sign_stations;   // stations facing a repeated sign
  size_t num_overlapping_pairs = 0; // station pairs that see common surface
};

// Throws std::invalid_argument for bad options and std::runtime_error naming
// the path when the output cannot be written. The dataset is assembled in a
// temporary sibling folder and renamed to `output_path` at the end, so an
// interrupted run leaves no half-written dataset. Progress goes to `log`.
SynthSummary WriteSynthDataset(const SynthOptions& options, const std::string& output_path,
                               std::ostream* log);

}  // namespace colmap_lidar::synth
