#include "stereo_rig/cycle_check.h"

#include <random>

#include <gtest/gtest.h>

namespace colmap_lidar {
namespace {

// Station poses world_from_station and all pairwise motions j_from_i.
std::vector<MotionEdge> CompleteGraph(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::vector<Rigid3d> station_from_world;
  for (int s = 0; s < n; ++s) {
    station_from_world.emplace_back(
        Eigen::Quaterniond(1, 0.1 * g(rng), 0.1 * g(rng), 0.1 * g(rng)).normalized(),
        Eigen::Vector3d(g(rng), g(rng), g(rng)));
  }
  std::vector<MotionEdge> edges;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      edges.push_back({i, j, station_from_world[j] * station_from_world[i].Inverse()});
    }
  }
  return edges;
}

size_t EdgeOf(const std::vector<MotionEdge>& edges, int i, int j) {
  for (size_t e = 0; e < edges.size(); ++e) {
    if (edges[e].station_i == i && edges[e].station_j == j) return e;
  }
  return edges.size();
}

// Makes a motion wrong: 10 degrees about y on top of the truth.
void TurnByTenDegrees(MotionEdge* edge) {
  edge->j_from_i = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(10 * M_PI / 180,
                                                                Eigen::Vector3d::UnitY())),
                           Eigen::Vector3d::Zero()) *
                   edge->j_from_i;
}

TEST(CycleCheck, ConsistentMotionsPassEveryTriplet) {
  const std::vector<MotionEdge> edges = CompleteGraph(5, 1);
  const auto results = CheckTripletCycles(edges, CycleCheckOptions());
  for (const EdgeCycleResult& r : results) {
    EXPECT_EQ(r.num_checks, 3);  // each edge closes a triangle with the 3 other stations
    EXPECT_EQ(r.success_rate, 1.0);
    EXPECT_TRUE(r.valid);
  }
}

TEST(CycleCheck, AWrongMotionFailsAllItsTripletsAndOnlyIt) {
  std::vector<MotionEdge> edges = CompleteGraph(5, 2);
  const size_t bad = EdgeOf(edges, 1, 3);
  TurnByTenDegrees(&edges[bad]);
  const auto results = CheckTripletCycles(edges, CycleCheckOptions());
  EXPECT_EQ(results[bad].success_rate, 0.0);
  EXPECT_FALSE(results[bad].valid);
  for (size_t e = 0; e < edges.size(); ++e) {
    if (e == bad) continue;
    const bool shares_a_station = edges[e].station_i == 1 || edges[e].station_i == 3 ||
                                  edges[e].station_j == 1 || edges[e].station_j == 3;
    // An edge touching the bad one is in one failing triplet of three.
    EXPECT_DOUBLE_EQ(results[e].success_rate, shares_a_station ? 2.0 / 3.0 : 1.0) << e;
    EXPECT_TRUE(results[e].valid) << e;
  }
}

// Leaving the wrong motion out (as the grid check does before the cycle
// check) gives every other edge its triplets among the rest only; the left-out
// edge has no result.
TEST(CycleCheck, EdgesLeftOutTakePartInNoTriplet) {
  std::vector<MotionEdge> edges = CompleteGraph(5, 2);
  const size_t bad = EdgeOf(edges, 1, 3);
  TurnByTenDegrees(&edges[bad]);
  std::vector<bool> take(edges.size(), true);
  take[bad] = false;
  const auto results = CheckTripletCyclesAmong(edges, take, CycleCheckOptions());
  ASSERT_EQ(results.size(), edges.size());
  EXPECT_FALSE(results[bad].has_value());
  for (size_t e = 0; e < edges.size(); ++e) {
    if (e == bad) continue;
    ASSERT_TRUE(results[e].has_value()) << e;
    const bool touches = (edges[e].station_i == 1 || edges[e].station_j == 1 ||
                          edges[e].station_i == 3 || edges[e].station_j == 3);
    // Edges at station 1 or 3 lose the triangle through 1-3: 2 of 3 remain.
    EXPECT_EQ(results[e]->num_checks, touches ? 2 : 3) << e;
    EXPECT_EQ(results[e]->success_rate, 1.0) << e;
  }
  EXPECT_THROW(CheckTripletCyclesAmong(edges, {true}, CycleCheckOptions()), std::invalid_argument);
}

TEST(CycleCheck, RotationOnlyModeMissesATranslationError) {
  std::vector<MotionEdge> edges = CompleteGraph(4, 3);
  const size_t bad = EdgeOf(edges, 0, 2);
  edges[bad].j_from_i.translation += Eigen::Vector3d(0.5, 0, 0);
  CycleCheckOptions tc;
  CycleCheckOptions rc;
  rc.mode = CycleCheckOptions::Mode::kRotation;
  EXPECT_FALSE(CheckTripletCycles(edges, tc)[bad].valid);
  EXPECT_TRUE(CheckTripletCycles(edges, rc)[bad].valid);
}

TEST(CycleCheck, ThresholdsAreTwoDegreesAndTenCentimetres) {
  for (const auto& [angle_deg, shift_m, pass] :
       {std::tuple(1.9, 0.0, true), std::tuple(2.1, 0.0, false), std::tuple(0.0, 0.095, true),
        std::tuple(0.0, 0.105, false)}) {
    std::vector<MotionEdge> edges = CompleteGraph(3, 4);
    edges[0].j_from_i = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(
                                    angle_deg * M_PI / 180, Eigen::Vector3d::UnitX())),
                                Eigen::Vector3d(0, 0, shift_m)) *
                        edges[0].j_from_i;
    const auto results = CheckTripletCycles(edges, CycleCheckOptions());
    EXPECT_EQ(results[0].valid, pass) << angle_deg << " deg, " << shift_m << " m";
  }
}

TEST(CycleCheck, EdgesInNoTripletStayValidAndBadInputIsRefused) {
  const std::vector<MotionEdge> chain = {{0, 1, Rigid3d()}, {1, 2, Rigid3d()}};
  for (const EdgeCycleResult& r : CheckTripletCycles(chain, CycleCheckOptions())) {
    EXPECT_EQ(r.num_checks, 0);
    EXPECT_TRUE(r.valid);
  }
  EXPECT_TRUE(CheckTripletCycles({}, CycleCheckOptions()).empty());
  EXPECT_THROW(CheckTripletCycles({{2, 2, Rigid3d()}}, CycleCheckOptions()),
               std::invalid_argument);
  CycleCheckOptions bad;
  bad.min_success_rate = 1.5;
  std::string error;
  EXPECT_FALSE(bad.Check(&error));
  EXPECT_NE(error.find("min_success_rate"), std::string::npos);
}

}  // namespace
}  // namespace colmap_lidar
