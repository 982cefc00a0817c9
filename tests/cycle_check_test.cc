#include "sfm/cycle_check.h"

#include <algorithm>
#include <cmath>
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

// The robust choice with the length-relative translation bound.
CycleCheckOptions Robust() {
  CycleCheckOptions options;
  options.robust = true;
  options.relative_translation_tolerance = 0.05;
  return options;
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

// The paper's vote (robust = false, prune = false), as Table I reports it.
TEST(CycleCheck, AWrongMotionFailsAllItsTripletsAndOnlyIt) {
  std::vector<MotionEdge> edges = CompleteGraph(5, 2);
  const size_t bad = EdgeOf(edges, 1, 3);
  TurnByTenDegrees(&edges[bad]);
  CycleCheckOptions paper;
  paper.robust = false;
  paper.prune = false;
  const auto results = CheckTripletCycles(edges, paper);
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
  // The robust choice rejects the wrong motion only; it reports the same
  // (paper's) success rates.
  CycleCheckOptions vote = Robust();  // the same tolerances, the paper's vote
  vote.robust = false;
  vote.prune = false;
  const auto voted = CheckTripletCycles(edges, vote);
  const auto robust = CheckTripletCycles(edges, Robust());
  for (size_t e = 0; e < edges.size(); ++e) {
    EXPECT_EQ(robust[e].valid, e != bad) << e;
    EXPECT_EQ(robust[e].success_rate, voted[e].success_rate) << e;
    EXPECT_EQ(robust[e].num_checks, voted[e].num_checks) << e;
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
  CycleCheckOptions fixed;
  fixed.relative_translation_tolerance = 0;  // the paper's fixed 0.1 m
  for (const auto& [angle_deg, shift_m, pass] :
       {std::tuple(1.9, 0.0, true), std::tuple(2.1, 0.0, false), std::tuple(0.0, 0.095, true),
        std::tuple(0.0, 0.105, false)}) {
    std::vector<MotionEdge> edges = CompleteGraph(3, 4);
    edges[0].j_from_i = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(
                                    angle_deg * M_PI / 180, Eigen::Vector3d::UnitX())),
                                Eigen::Vector3d(0, 0, shift_m)) *
                        edges[0].j_from_i;
    fixed.robust = false;
    fixed.prune = false;
    EXPECT_EQ(CheckTripletCycles(edges, fixed)[0].valid, pass) << angle_deg << " deg, " << shift_m << " m";
    // Robust: one triplet cannot tell which motion is wrong; one of the three goes.
    fixed.robust = true;
    int rejected = 0;
    for (const EdgeCycleResult& r : CheckTripletCycles(edges, fixed)) rejected += r.valid ? 0 : 1;
    EXPECT_EQ(rejected, pass ? 0 : 1) << angle_deg << " deg, " << shift_m << " m";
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
  bad = CycleCheckOptions();
  bad.relative_translation_tolerance = -0.1;
  EXPECT_FALSE(bad.Check(&error));
  EXPECT_NE(error.find("relative_translation_tolerance"), std::string::npos);
}

// Poses of stations on a circle of circumference `n` metres (1 m apart),
// x along the path, z up: station_from_world at arc position s (metres).
Rigid3d StationOnLoop(double s, int n) {
  const double radius = n / (2 * M_PI), angle = s / radius;
  const Eigen::Matrix3d world_from_station =
      Eigen::AngleAxisd(angle + M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d position(radius * std::cos(angle), radius * std::sin(angle), 1.5);
  const Rigid3d world_from(Eigen::Quaterniond(world_from_station), position);
  return world_from.Inverse();
}

Rigid3d Noisy(const Rigid3d& motion, std::mt19937* rng, double rotation_deg, double translation_m) {
  std::normal_distribution<double> g(0, 1);
  const Eigen::Vector3d axis = Eigen::Vector3d(g(*rng), g(*rng), g(*rng)).normalized();
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(rotation_deg * M_PI / 180 * g(*rng), axis));
  return Rigid3d(turn, translation_m * Eigen::Vector3d(g(*rng), g(*rng), g(*rng))) * motion;
}

// KITTI's stereo motions are a few per cent too long: composed over a triplet
// of 1.5 m frames (pairs up to 12 m apart) they miss 0.1 m, but stay within 5% of
// the triplet's length; a wrong shift of 3 m on a loop of 1 m spacing still
// fails.
TEST(CycleCheck, TranslationBoundGrowsWithTheTripletsLength) {
  for (uint32_t seed = 1; seed <= 5; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> scale(1.01, 1.04);
    const int n = 60;
    std::vector<MotionEdge> edges;
    for (int i = 0; i < 12; ++i) {
      for (int j = i + 1; j < 12 && j <= i + 8; ++j) {
        Rigid3d motion = StationOnLoop(1.5 * j, n) * StationOnLoop(1.5 * i, n).Inverse();
        motion.translation *= scale(rng);
        edges.push_back({i, j, Noisy(motion, &rng, 0.02, 0.005)});
      }
    }
    CycleCheckOptions fixed;  // the paper's check: 0.1 m, vote
    fixed.relative_translation_tolerance = 0;
    fixed.robust = false;
    fixed.prune = false;
    int rejected_fixed = 0, rejected_relative = 0;
    const auto with_fixed = CheckTripletCycles(edges, fixed);
    const auto with_relative = CheckTripletCycles(edges, Robust());
    for (size_t e = 0; e < edges.size(); ++e) {
      rejected_fixed += with_fixed[e].valid ? 0 : 1;
      rejected_relative += with_relative[e].valid ? 0 : 1;
    }
    EXPECT_GT(rejected_fixed, 5) << seed;  // of 60
    EXPECT_EQ(rejected_relative, 0) << seed;
    // Station 4 shifted by 3 m along the path in its motions to 2 and 6.
    for (size_t e = 0; e < edges.size(); ++e) {
      if (!(edges[e].station_i == 2 && edges[e].station_j == 4)) continue;
      std::vector<MotionEdge> shifted = edges;
      shifted[e].j_from_i = StationOnLoop(1.5 * 4 + 3, n) * StationOnLoop(1.5 * 2, n).Inverse();
      const auto results = CheckTripletCycles(shifted, Robust());
      EXPECT_FALSE(results[e].valid) << seed;
      EXPECT_EQ(results[e].num_passed, 0) << seed;
    }
  }
}

// Repeated patterns with a period of 3 m along a loop of stations 1 m apart:
// station i is also seen as if it stood 3 m_i further on (m_i in {-1, 0, 1}),
// and every pair farther apart than neighbours got its motion from that
// alternative world. The wrong motions (m_i != m_j) are more than half of
// all edges and consistent with each other, so a correct neighbour motion
// between stations with m_i != m_{i+1} fails nearly all its triplets and
// the paper's vote rejects it, keeping most wrong motions. Neighbours share
// the most inliers: grown from the strongest edges, the robust choice keeps
// the true world (correct neighbours kept, wrong motions rejected).
TEST(CycleCheck, RobustChoiceKeepsTheTruthWhenConsistentWrongMotionsAreTheMajority) {
  for (uint32_t seed = 1; seed <= 5; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> period(-1, 1);
    std::uniform_real_distribution<double> jitter(0, 100);
    const int n = 36 + 4 * static_cast<int>(seed), max_distance = 6;
    std::vector<int> m(n);
    for (int& v : m) v = period(rng);
    std::vector<MotionEdge> edges;
    std::vector<bool> wrong;
    std::vector<int> distance;
    for (int i = 0; i < n; ++i) {
      for (int d = 1; d <= max_distance; ++d) {
        const int j = (i + d) % n;
        const bool alternative = d > 1;
        const Rigid3d motion =
            alternative ? StationOnLoop(j + 3.0 * m[j], n) * StationOnLoop(i + 3.0 * m[i], n).Inverse()
                        : StationOnLoop(j, n) * StationOnLoop(i, n).Inverse();
        MotionEdge edge{i, j, Noisy(motion, &rng, 0.05, 0.01)};
        edge.weight = 1000.0 / d + jitter(rng);  // inliers fall with the distance
        edges.push_back(edge);
        wrong.push_back(alternative && m[i] != m[j]);
        distance.push_back(d);
      }
    }
    const int num_wrong = static_cast<int>(std::count(wrong.begin(), wrong.end(), true));
    ASSERT_GT(2 * num_wrong, static_cast<int>(edges.size())) << seed;
    auto count = [&](const std::vector<EdgeCycleResult>& results, int* neighbours_rejected,
                     int* wrong_rejected, int* correct_rejected) {
      *neighbours_rejected = *wrong_rejected = *correct_rejected = 0;
      for (size_t e = 0; e < edges.size(); ++e) {
        if (wrong[e]) {
          *wrong_rejected += results[e].valid ? 0 : 1;
        } else {
          *correct_rejected += results[e].valid ? 0 : 1;
          if (distance[e] == 1) *neighbours_rejected += results[e].valid ? 0 : 1;
        }
      }
    };
    int neighbours_rejected, wrong_rejected, correct_rejected;
    CycleCheckOptions paper;
    paper.robust = false;
    paper.prune = false;
    count(CheckTripletCycles(edges, paper), &neighbours_rejected, &wrong_rejected,
          &correct_rejected);
    // The paper's vote: the neighbours across a change of m_i fall.
    EXPECT_GT(neighbours_rejected, n / 3) << seed;
    count(CheckTripletCycles(edges, Robust()), &neighbours_rejected, &wrong_rejected,
          &correct_rejected);
    EXPECT_LE(neighbours_rejected, n / 20) << seed;
    EXPECT_GE(wrong_rejected, 0.95 * num_wrong) << seed << ": " << wrong_rejected << " of " << num_wrong;
    // Correct motions farther apart than neighbours whose triangles with the
    // kept motions all hold a wrong one cannot be verified and are rejected
    // too (here up to half of them: a loss of redundancy, not of stations).
    EXPECT_LE(correct_rejected, 0.5 * (edges.size() - num_wrong)) << seed;
  }
}

// Without weights: 60% of a complete graph's motions replaced by random wrong
// ones. A correct motion's triplet passes only when both other motions are
// correct (16%), so the paper's vote rejects nearly every correct motion;
// growing from the most consistent edges recovers at least 90% of them.
TEST(CycleCheck, RobustChoiceAndPrunedVoteSurviveAMajorityOfRandomWrongMotions) {
  for (uint32_t seed = 1; seed <= 5; ++seed) {
    const int n = 24;
    std::vector<MotionEdge> edges = CompleteGraph(n, 100 + seed);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<bool> wrong(edges.size(), false);
    for (size_t e = 0; e < edges.size(); ++e) {
      if (u(rng) >= 0.6) continue;
      wrong[e] = true;
      const Eigen::Vector3d axis = Eigen::Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5).normalized();
      edges[e].j_from_i =
          Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd((5 + 30 * u(rng)) * M_PI / 180, axis)),
                  Eigen::Vector3d(2 * u(rng) - 1, 2 * u(rng) - 1, 2 * u(rng) - 1)) *
          edges[e].j_from_i;
    }
    const int num_wrong = static_cast<int>(std::count(wrong.begin(), wrong.end(), true));
    const int num_correct = static_cast<int>(edges.size()) - num_wrong;
    CycleCheckOptions paper;
    paper.robust = false;
    paper.prune = false;
    int correct_kept_paper = 0, correct_kept = 0, wrong_rejected = 0;
    const auto old_results = CheckTripletCycles(edges, paper);
    const auto results = CheckTripletCycles(edges, Robust());
    for (size_t e = 0; e < edges.size(); ++e) {
      if (wrong[e]) {
        wrong_rejected += results[e].valid ? 0 : 1;
      } else {
        correct_kept_paper += old_results[e].valid ? 1 : 0;
        correct_kept += results[e].valid ? 1 : 0;
      }
    }
    EXPECT_LT(correct_kept_paper, 0.2 * num_correct) << seed;
    EXPECT_GE(correct_kept, 0.9 * num_correct) << seed << ": " << correct_kept << " of " << num_correct;
    EXPECT_GE(wrong_rejected, 0.95 * num_wrong) << seed << ": " << wrong_rejected << " of " << num_wrong;
    // The pruned vote (the default): the worst motion out, recount. Random
    // wrong motions fail nearly all their triplets and go first; the correct
    // ones then pass among themselves.
    const auto pruned = CheckTripletCycles(edges, CycleCheckOptions());
    int correct_kept_pruned = 0, wrong_rejected_pruned = 0;
    for (size_t e = 0; e < edges.size(); ++e) {
      if (wrong[e]) {
        wrong_rejected_pruned += pruned[e].valid ? 0 : 1;
      } else {
        correct_kept_pruned += pruned[e].valid ? 1 : 0;
      }
      EXPECT_EQ(pruned[e].success_rate, old_results[e].success_rate) << "r_s stays the paper's";
    }
    EXPECT_GE(correct_kept_pruned, 0.9 * num_correct) << seed << ": " << correct_kept_pruned;
    EXPECT_GE(wrong_rejected_pruned, 0.95 * num_wrong) << seed << ": " << wrong_rejected_pruned;
  }
}

}  // namespace
}  // namespace colmap_lidar
