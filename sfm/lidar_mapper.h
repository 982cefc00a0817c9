// The controller of `colmap_lidar_mapper` without subcommand: the paper's
// pipeline (Fig. 2) from a COLMAP database, the scans and the rig to COLMAP
// sparse models, stage by stage, each timed and logged with its counts:
//   1. stations (left + right image + scan) and the relative motion of every
//      candidate station pair (sfm/relative_motions.h);
//   2. validation: grid consistency, the image check and triplet cycles
//      (sfm/pair_validation.h);
//   3. global poses: maximum spanning tree + SE(3) pose graph per connected
//      part, motions far from the tree's poses left out (sfm/global_poses.h);
//   4. RANSAC triangulation of the tracks of COLMAP's verified matches
//      (sfm/triangulation.h);
//   5. joint bundle adjustment: reprojection, LiDAR point-to-plane and joint
//      residuals, lidar_from_rig refined, outliers removed, associations
//      recomputed each round (sfm/joint_refinement.h);
//      when it moved lidar_from_rig noticeably, stages 2 to 5 run once more
//      with the refined extrinsic (the grid check depends on it);
//   6. output: OUT/0, OUT/1, ... (largest first) COLMAP models with both
//      images of every station, OUT/k/lidar_cloud.ply (the scans merged in
//      the model frame, voxel-downsampled), OUT/k/rig.json (with the
//      refined lidar_from_rig), and OUT/report.json.
#pragma once

#include <iosfwd>
#include <string>

#include "colmap_ext/sparse_model.h"
#include "sfm/joint_refinement.h"
#include "sfm/pair_validation.h"
#include "sfm/global_poses.h"
#include "sfm/relative_motions.h"
#include "sfm/triangulation.h"

namespace colmap_lidar {

struct LidarMapperPaths {
  std::string database_path;
  std::string image_path;  // for the points' colours; may be empty (grey)
  std::string lidar_path;
  std::string rig_config_path;
  std::string output_path;
  // False, saying which, when the database, rig config or output path is empty.
  bool Check(std::string* error) const;
};

struct LidarMapperOptions {
  RelativeMotionsOptions motions;
  PairValidationOptions validation = PairValidationOptions::ForTheMapper();
  PoseGraphOptions pose_graph;
  TriangulationOptions triangulation;
  bool joint_bundle_adjustment = true;  // stage 5; off: poses of the pose graph
  // Stages 2 to 5 once more, validating with the refined extrinsic, when
  // the bundle adjustment moved lidar_from_rig by at least either amount.
  bool revalidate = true;
  double revalidate_min_rotation_deg = 0.2;
  double revalidate_min_translation_m = 0.01;
  // The second pass's models start from the first pass's adjusted poses
  // where its pose graph puts every station within these of them.
  double warm_start_max_rotation_deg = 1.0;
  double warm_start_max_translation_m = 0.2;
  JointRefinementOptions refinement;
  // The scans' planes for the joint adjustment, indexed at one point per
  // 5 cm voxel: on the generated 60-station loop the same accuracy as every
  // point (rigid ATE 2.6 against 2.8 mm, scale error 0.020 against 0.024%)
  // with a fifth less peak memory (docs/BENCHMARKS.md).
  ScanPlanesOptions planes = [] {
    ScanPlanesOptions o;
    o.index_voxel_size = 0.05;
    return o;
  }();
  ModelFormat format = ModelFormat::kBinary;
  double cloud_voxel_size = 0.05;  // metres, merged LiDAR cloud; 0 = every point
  // OUT/k also gets COLMAP 3.12's rigs.bin and frames.bin (rigs.txt and
  // frames.txt for TXT): the stereo rig (the left camera its reference, the
  // right one at its refined cam_from_rig) and one frame per station at its
  // rig_from_world. COLMAP 3.8 reads the folder as before (it ignores them).
  bool rigs_and_frames = false;
  // A finished model contradicts its own LiDAR where two of its stations
  // within the grid's range have scans with r_c at most this one way (a
  // warning and report.json's lidar_contradictions). Below the 0.6 of the
  // validation: with the grid's grazing margin KITTI's correct motions up to
  // three frames apart score 0.67 and more, the generated loop's 0.82 and
  // more, and a station placed 1.5 m into the facade it faces 0.5-0.55
  // (ModelScanContradictions.AStationPlacedWrongContradictsItsNeighbours).
  double model_contradiction_ratio = 0.55;
  // Both model checks (scans and images) take the station pairs whose views
  // turn by at most this from each other.
  double model_check_max_rotation_deg = 30;
  // The image check warns when more than this share of the pairs checked
  // contradict the model: it rejects a few correct motions too (1 or 2 of
  // 60 pairs of the correct facade models at 5 m; the folded facade model
  // 268 of 312). report.json counts them either way.
  double model_image_contradiction_share = 0.1;
  int min_component_stations = 2;  // smaller parts are not written
  // For every stage (each child's own num_threads is set from it); -1 = all
  // cores.
  int num_threads = -1;
  bool Check(std::string* error) const;
};

// Whether `output_path` can take a mapper run's output: a folder (created if
// missing) that holds no numbered model and no report.json yet and can be
// written into. Checked before any work; the message names the path.
bool CheckOutputFolder(const std::string& output_path, std::string* error);

// Runs the pipeline (a LidarMapper controller, one method per stage, in
// lidar_mapper.cc). Returns 0 on success, 1 when an input cannot be used or
// no model can be built (message naming the file or the reason on `err`), 2
// for bad options. OUT must not already hold a model (OUT/0); models are
// written through temporary folders renamed into place.
int RunLidarMapper(const LidarMapperPaths& paths, const LidarMapperOptions& options,
                   std::ostream& out, std::ostream& err);

}  // namespace colmap_lidar
