// Global pose initialisation of the stations (paper, "Global Pose
// Initialization"): a maximum spanning tree over the valid relative motions,
// weighted by their numbers of correspondences, chains the motions into
// initial poses; a pose graph over all valid motions then refines them, with
// the SE(3) logarithm of each motion's disagreement as its residual.
//
// Stations are indices 0..num_stations-1. A motion edge gives j_from_i =
// left_j_from_left_i; the poses are rig_from_world (the rig frame is the left
// camera's). Each connected part of the graph is its own component, with its
// own world frame: the root station (the one with the most correspondences
// over its edges, ties to the lower index) at the origin, as COLMAP's models
// are independent.
#pragma once

#include <string>
#include <vector>

#include "base/rigid3.h"

namespace colmap_lidar {

struct PoseGraphEdge {
  int station_i = -1;
  int station_j = -1;
  Rigid3d j_from_i;
  double weight = 1;  // the spanning tree's weight: correspondences; > 0
};

struct PoseGraphOptions {
  // Weights of the residual: rotation (radians) and translation (metres)
  // parts of Log(measured^-1 * estimated); a 1 degree error weighs as
  // rotation_weight * 0.01745, a 1 cm one as translation_weight * 0.01.
  double rotation_weight = 1.0;
  double translation_weight = 1.0;
  // Huber loss on the weighted residual norm; 0 = plain least squares.
  double huber_scale = 0.1;
  // Edges whose motion disagrees with the spanning tree's poses by more than
  // this are left out of the optimisation (PoseGraphComponent::
  // inconsistent_edges). Generous: drift along the tree is centimetres.
  double max_tree_disagreement_deg = 10;
  double max_tree_disagreement_m = 1.0;
  int max_num_iterations = 100;
  int num_threads = 1;  // -1 = all cores
  bool Check(std::string* error) const;
};

struct PoseGraphComponent {
  std::vector<int> stations;             // sorted
  int root = -1;                         // station at the origin
  std::vector<size_t> tree_edges;        // indices into the edges
  std::vector<size_t> edges;             // the edges optimised (tree + consistent)
  std::vector<size_t> inconsistent_edges;  // left out: too far from the tree's poses
  // By station index (size num_stations); only the component's are set.
  std::vector<Rigid3d> rig_from_world;
  double initial_cost = 0;  // Ceres cost at the spanning-tree poses
  double final_cost = 0;
  int num_iterations = 0;
};

// The connected components of the stations under `edges` (stations without
// any edge are left out), largest first (ties: lowest station first).
std::vector<std::vector<int>> ConnectedComponents(int num_stations,
                                                  const std::vector<PoseGraphEdge>& edges);

// Kruskal's maximum spanning forest: indices of the chosen edges, in the
// order chosen (largest weight first; ties to the lower edge index).
std::vector<size_t> MaximumSpanningForest(int num_stations,
                                          const std::vector<PoseGraphEdge>& edges);

// Spanning-tree initialisation and pose-graph refinement of every component
// with at least two stations, largest first. Throws std::invalid_argument
// for bad options, station indices out of range, self loops or weights <= 0.
std::vector<PoseGraphComponent> EstimateGlobalPoses(int num_stations,
                                                    const std::vector<PoseGraphEdge>& edges,
                                                    const PoseGraphOptions& options);

}  // namespace colmap_lidar
