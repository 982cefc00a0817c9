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
//
// Translation tolerance. A triplet's composition accumulates the errors of
// its three motions, and stereo motions err in proportion to their length
// (KITTI: 1 to 4% too long), so the translation bound of a triplet is
//   max(max_translation_m, relative_translation_tolerance * (|t_ij| + |t_jk| + |t_ki|)):
// 0.1 m for short triplets, 5% of the path around the triangle for long ones
// with relative_translation_tolerance = 0.05 (the default; 0 keeps 0.1 m).
//
// Which edges are valid. With robust = false and prune = false, the paper's
// vote: an edge is valid if r_s over all its triplets reaches
// min_success_rate (prune = true, the default, recounts after removing the
// worst; see the option). That vote
// inverts when wrong motions are the majority: the triplets of a correct
// motion then mostly hold two wrong (possibly mutually consistent) motions
// and it fails, while consistent wrong motions pass. With robust = true (not
// the default yet, see docs/BENCHMARKS.md) the choice is made over a consistent subset that grows from the
// strongest edges and is then pruned and completed:
//   1. order the edges by weight (MotionEdge::weight, e.g. inlier count;
//      larger first), then by r_s over all edges, then by the mean
//      normalised cycle error of their triplets (smaller first);
//   2. grow: take the edges in that order, keeping one when its triplets
//      whose two other edges are already kept pass at a rate >=
//      min_success_rate (or there is no such triplet);
//   3. prune: while a kept edge has r_s < min_success_rate over the kept
//      edges, remove the worst one (lowest r_s; ties: smaller weight, larger
//      mean error, later in the order) and update the triplets it was in;
//   4. re-admit, best first, rejected edges with r_s >= min_success_rate
//      against the kept ones (at least one such triplet) that leave every
//      kept edge passing;
//   5. an edge with no triplet whose two other edges are kept is judged by
//      the paper's vote over all its triplets (in no triplet at all: valid).
// The result's counts and r_s are the paper's (over all triplets, as with
// robust = false); only `valid` is the robust choice. When the wrong
// motions form one consistent alternative world with more edges than the
// true one, only the weights can tell them apart: give the inlier counts.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "base/rigid3.h"

namespace colmap_lidar {

struct CycleCheckOptions {
  enum class Mode { kTransform, kRotation };
  Mode mode = Mode::kTransform;
  double max_rotation_deg = 2.0;     // degrees
  double max_translation_m = 0.1;    // metres (kTransform only)
  double min_success_rate = 0.6;     // r_s threshold, in [0, 1]
  // Translation bound relative to the triplet's summed translation lengths
  // (kTransform only; 0: the fixed max_translation_m alone, the paper's).
  // 0.05 by default: with the fixed 0.1 m the cycle check fails 22 of KITTI
  // 02's 36 correct motions (stereo motions of 10-40 m err by 1-4%), with
  // 5% none; the generated loop's triplets (a few metres) keep the 0.1 m.
  double relative_translation_tolerance = 0.05;
  // The grown and pruned choice (true) or a vote (false); see above.
  bool robust = false;
  // The vote (robust = false): the paper's over all triplets (false), or
  // pruned (true, the default): the motion with the lowest r_s below
  // min_success_rate (ties: the most failed triplets) is removed with its
  // triplets and the others recounted, until every motion left passes; a
  // removed motion comes back when its triplets with the motions left pass
  // at min_success_rate (at least one such triplet); a motion left with no
  // triplet although it had some is kept only where it joins stations the
  // kept motions do not connect otherwise. A correct motion whose
  // one or two triplets hold a wrong motion fails the paper's vote (r_s 0);
  // once the wrong motion, which fails most of its triplets, is removed it
  // passes. The reported r_s stays the paper's either way.
  bool prune = true;
  bool Check(std::string* error) const;
};

// One relative motion: j_from_i between stations i != j (indices).
struct MotionEdge {
  int station_i = -1;
  int station_j = -1;
  Rigid3d j_from_i;
  // Strength of the motion for the robust choice, e.g. its inlier count;
  // larger is stronger. 0 (the default) for all edges: r_s alone decides.
  double weight = 0;
  // The motion's covariance where its estimator gave one
  // (RelativeMotion::covariance: left perturbation of j_from_i, [m; rad]);
  // the LiDAR backbone tests only motions that have one.
  std::optional<Matrix6d> covariance = std::nullopt;
};

struct EdgeCycleResult {
  int num_checks = 0;        // triplets the edge is part of
  int num_passed = 0;
  double success_rate = 1;   // num_passed / num_checks; 1 when num_checks == 0
  bool valid = true;         // success_rate >= min_success_rate (no triplet: valid); robust: kept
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
