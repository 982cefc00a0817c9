// Global pose initialisation (sfm/global_poses.h): spanning forest,
// components, and the pose graph against known trajectories.
#include "sfm/global_poses.h"

#include <algorithm>
#include <random>

#include <gtest/gtest.h>

namespace colmap_lidar {
namespace {

// A wandering trajectory of rig_from_world poses, about 1 m apart.
std::vector<Rigid3d> Trajectory(int n, std::mt19937& rng) {
  std::normal_distribution<double> noise(0, 1);
  std::vector<Rigid3d> rig_from_world;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  double yaw = 0;
  for (int k = 0; k < n; ++k) {
    yaw += 0.15 * noise(rng);
    position += Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0.05 * noise(rng));
    const Eigen::Quaterniond world_from_rig(
        Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
        Eigen::AngleAxisd(0.05 * noise(rng), Eigen::Vector3d::UnitX()));
    rig_from_world.push_back(Rigid3d(world_from_rig, position).Inverse());
  }
  return rig_from_world;
}

Rigid3d Noisy(const Rigid3d& motion, double rotation_rad, double translation_m,
              std::mt19937& rng) {
  std::normal_distribution<double> noise(0, 1);
  Vector6d twist;
  for (int k = 0; k < 3; ++k) twist[k] = translation_m * noise(rng);
  for (int k = 3; k < 6; ++k) twist[k] = rotation_rad * noise(rng);
  return Exp(twist) * motion;
}

// Worst position and rotation error of `estimate` (world = the root's frame)
// against `truth`, after expressing the truth in the root's frame.
std::pair<double, double> WorstError(const std::vector<Rigid3d>& estimate,
                                     const std::vector<Rigid3d>& truth, int root) {
  const Rigid3d world_from_root = truth[static_cast<size_t>(root)].Inverse();
  double position = 0, rotation = 0;
  for (size_t s = 0; s < truth.size(); ++s) {
    const Rigid3d expected = truth[s] * world_from_root;
    position = std::max(position, (estimate[s].Inverse().translation -
                                   expected.Inverse().translation).norm());
    rotation = std::max(rotation, RotationDistanceDeg(estimate[s].rotation, expected.rotation));
  }
  return {position, rotation};
}

// Noise-free motions give the true poses exactly; noisy ones (0.1 degree,
// 5 mm per axis) with every pair up to 3 stations apart: the pose graph beats
// the spanning tree alone and stays within the drift such noise allows over
// 30 stations, for several seeds.
TEST(GlobalPoses, RecoversTrajectoriesFromRedundantNoisyMotions) {
  for (const uint32_t seed : {1u, 2u, 3u, 4u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    std::mt19937 rng(seed);
    const int n = 30;
    const std::vector<Rigid3d> truth = Trajectory(n, rng);
    for (const double noise : {0.0, 1.0}) {
      std::vector<PoseGraphEdge> edges;
      for (int i = 0; i < n; ++i) {
        for (int j = i + 1; j < n && j <= i + 3; ++j) {
          const Rigid3d motion = truth[static_cast<size_t>(j)] * truth[static_cast<size_t>(i)].Inverse();
          edges.push_back({i, j, Noisy(motion, noise * 0.1 * M_PI / 180, noise * 0.005, rng),
                           100.0 + static_cast<double>(rng() % 100)});
        }
      }
      PoseGraphOptions options;
      const std::vector<PoseGraphComponent> components = EstimateGlobalPoses(n, edges, options);
      ASSERT_EQ(components.size(), 1u);
      const PoseGraphComponent& c = components[0];
      EXPECT_EQ(c.stations.size(), static_cast<size_t>(n));
      EXPECT_EQ(c.tree_edges.size(), static_cast<size_t>(n - 1));
      EXPECT_EQ(c.edges.size(), edges.size());
      const auto [position, rotation] = WorstError(c.rig_from_world, truth, c.root);
      if (noise == 0) {
        EXPECT_LT(position, 1e-9);
        EXPECT_LT(rotation, 1e-7);
        EXPECT_LT(c.final_cost, 1e-20);
      } else {
        // Random-walk drift over 30 m of 0.17 degree (3 axes x 0.1) motions.
        EXPECT_LT(position, 0.15);
        EXPECT_LT(rotation, 0.6);
        EXPECT_LT(c.final_cost, c.initial_cost);
        // The spanning tree alone, for comparison: chaining noise is worse.
        PoseGraphOptions no_refinement;
        no_refinement.max_num_iterations = 0;
        const auto tree_only = EstimateGlobalPoses(n, edges, no_refinement);
        const auto [tree_position, tree_rotation] =
            WorstError(tree_only[0].rig_from_world, truth, tree_only[0].root);
        EXPECT_LT(position, tree_position);
      }
    }
  }
}

// Maximum spanning forest: the heaviest edges that close no cycle.
// Wrong motions that got through the validation, lighter than the true
// chain (as the sign-driven ones along a corridor: a station shifted by
// the signs' spacing), are left out of the optimisation and the poses stay
// exact; without the check they bend the trajectory.
TEST(GlobalPoses, MotionsFarFromTheSpanningTreeAreLeftOut) {
  for (const uint32_t seed : {5u, 6u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    std::mt19937 rng(seed);
    const int n = 20;
    const std::vector<Rigid3d> truth = Trajectory(n, rng);
    std::vector<PoseGraphEdge> edges;
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < std::min(n, i + 3); ++j) {
        edges.push_back({i, j, truth[static_cast<size_t>(j)] * truth[static_cast<size_t>(i)].Inverse(),
                         500.0 - 100 * (j - i)});
      }
    }
    // Four wrong motions: the true one shifted 12.9 m, or turned 30 degrees.
    const std::vector<std::pair<int, int>> wrong = {{1, 13}, {2, 14}, {5, 17}, {7, 9}};
    std::vector<size_t> wrong_index;
    for (const auto& [i, j] : wrong) {
      Rigid3d motion = truth[static_cast<size_t>(j)] * truth[static_cast<size_t>(i)].Inverse();
      if (j - i > 2) {
        motion.translation += Eigen::Vector3d(12.9, 0, 0);
      } else {
        motion.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.52, Eigen::Vector3d::UnitZ())) *
                          motion.rotation;
      }
      wrong_index.push_back(edges.size());
      edges.push_back({i, j, motion, 150});
    }
    PoseGraphOptions options;
    const std::vector<PoseGraphComponent> result = EstimateGlobalPoses(n, edges, options);
    ASSERT_EQ(result.size(), 1u);
    std::vector<size_t> left_out = result[0].inconsistent_edges;
    std::sort(left_out.begin(), left_out.end());
    EXPECT_EQ(left_out, wrong_index);
    const auto [position, rotation] = WorstError(result[0].rig_from_world, truth, result[0].root);
    EXPECT_LT(position, 1e-6);
    EXPECT_LT(rotation, 1e-6);
    // With the check off (thresholds beyond the errors) the same edges bend it.
    options.max_tree_disagreement_deg = 180;
    options.max_tree_disagreement_m = 100;
    const std::vector<PoseGraphComponent> bent = EstimateGlobalPoses(n, edges, options);
    EXPECT_TRUE(bent[0].inconsistent_edges.empty());
    EXPECT_GT(WorstError(bent[0].rig_from_world, truth, bent[0].root).first, 0.05);
  }
}

TEST(GlobalPoses, SpanningForestTakesTheHeaviestEdges) {
  // Triangle 0-1-2 (weights 5, 3, 1) and an edge 3-4.
  const std::vector<PoseGraphEdge> edges = {
      {0, 1, Rigid3d(), 5}, {1, 2, Rigid3d(), 1}, {0, 2, Rigid3d(), 3}, {3, 4, Rigid3d(), 2}};
  EXPECT_EQ(MaximumSpanningForest(6, edges), (std::vector<size_t>{0, 2, 3}));
}

// Two separate parts become two components, the larger first; a station
// without edges is in none; each component has its root at the origin.
TEST(GlobalPoses, DisconnectedPartsBecomeSeparateComponents) {
  std::mt19937 rng(7);
  const std::vector<Rigid3d> truth = Trajectory(9, rng);
  auto edge = [&](int i, int j, double weight) {
    return PoseGraphEdge{i, j, truth[static_cast<size_t>(j)] * truth[static_cast<size_t>(i)].Inverse(),
                         weight};
  };
  // Part A: 0-1-2 ; part B: 4-5-6-7 ; station 3 and 8 alone.
  const std::vector<PoseGraphEdge> edges = {edge(0, 1, 10), edge(1, 2, 10), edge(0, 2, 5),
                                            edge(4, 5, 10), edge(5, 6, 30), edge(6, 7, 10)};
  const std::vector<std::vector<int>> parts = ConnectedComponents(9, edges);
  ASSERT_EQ(parts.size(), 2u);
  EXPECT_EQ(parts[0], (std::vector<int>{4, 5, 6, 7}));
  EXPECT_EQ(parts[1], (std::vector<int>{0, 1, 2}));
  const std::vector<PoseGraphComponent> components =
      EstimateGlobalPoses(9, edges, PoseGraphOptions());
  ASSERT_EQ(components.size(), 2u);
  EXPECT_EQ(components[0].stations, parts[0]);
  EXPECT_EQ(components[0].root, 5);  // 40 correspondences (6 has 40 too; lower index)
  EXPECT_EQ(components[0].edges.size(), 3u);
  EXPECT_EQ(components[1].root, 1);
  for (const PoseGraphComponent& c : components) {
    const Rigid3d& root = c.rig_from_world[static_cast<size_t>(c.root)];
    EXPECT_LT(root.translation.norm(), 1e-12);
    EXPECT_LT(RotationAngleDeg(root.rotation), 1e-9);
    const auto [position, rotation] = WorstError(
        [&] {
          std::vector<Rigid3d> v;
          for (int s : c.stations) v.push_back(c.rig_from_world[static_cast<size_t>(s)]);
          return v;
        }(),
        [&] {
          std::vector<Rigid3d> v;
          for (int s : c.stations) v.push_back(truth[static_cast<size_t>(s)]);
          return v;
        }(),
        static_cast<int>(std::find(c.stations.begin(), c.stations.end(), c.root) -
                         c.stations.begin()));
    EXPECT_LT(position, 1e-9);
    EXPECT_LT(rotation, 1e-7);
  }
}

TEST(GlobalPoses, BadInputIsRefused) {
  PoseGraphOptions options;
  EXPECT_THROW(EstimateGlobalPoses(2, {{0, 2, Rigid3d(), 1}}, options), std::invalid_argument);
  EXPECT_THROW(EstimateGlobalPoses(2, {{1, 1, Rigid3d(), 1}}, options), std::invalid_argument);
  EXPECT_THROW(EstimateGlobalPoses(2, {{0, 1, Rigid3d(), 0}}, options), std::invalid_argument);
  options.rotation_weight = 0;
  EXPECT_THROW(EstimateGlobalPoses(2, {{0, 1, Rigid3d(), 1}}, options), std::invalid_argument);
  EXPECT_TRUE(EstimateGlobalPoses(3, {}, PoseGraphOptions()).empty());
}

}  // namespace
}  // namespace colmap_lidar
