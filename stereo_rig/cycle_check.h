// Triplet cycle checks on the relative motions between stations (paper,
// "Relative Motion Validation", second step).
//
// For every triplet of stations (i, j, k) whose three motions exist, the
// composition T_ki T_jk T_ij (T_ab = b_from_a) should be the identity. A
// check passes if its rotation angle is below max_rotation_deg and (in the
// TC mode) its translation below max_translation_m. Every edge keeps its
// success rate r_s = passed / involved checks; an edge with r_s below
// min_success_rate is invalid. Modes: kTransform (rotation and translation,
// the paper's check and "TC"), kRotation (rotation only, "RC" as OpenMVG).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "colmap_ext/rigid3.h"

namespace colmap_lidar {

struct CycleCheckOptions {
  enum class Mode { kTransform, kRotation };
  Mode mode = Mode::kTransform;
  double max_rotation_deg = 2.0;     // degrees
  double max_translation_m = 0.1;    // metres (kTransform only)
  double min_success_rate = 0.6;     // r_s threshold, in [0, 1]
  bool Check(std::string* error) const;
};

// One relative motion: j_from_i between stations i != j (indices).
struct MotionEdge {
  int station_i = -1;
  int station_j = -1;
  Rigid3d j_from_i;
};

struct EdgeCycleResult {
  int num_checks = 0;        // triplets the edge is part of
  int num_passed = 0;
  double success_rate = 1;   // num_passed / num_checks; 1 when num_checks == 0
  bool valid = true;         // success_rate >= min_success_rate (no triplet: valid)
};

// Results per edge, in the order of `edges`. Throws std::invalid_argument
// for bad options or an edge with i == j; duplicate edges use the first.
std::vector<EdgeCycleResult> CheckTripletCycles(const std::vector<MotionEdge>& edges,
                                                const CycleCheckOptions& options);

// The same over the edges with take[e] set only (the others take no part in
// any triplet); nullopt for the edges not taken. take.size() must equal
// edges.size() (std::invalid_argument otherwise).
std::vector<std::optional<EdgeCycleResult>> CheckTripletCyclesAmong(
    const std::vector<MotionEdge>& edges, const std::vector<bool>& take,
    const CycleCheckOptions& options);

}  // namespace colmap_lidar
