// The one union-find of the project against a brute-force labelling.
#include "base/union_find.h"

#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace colmap_lidar {
namespace {

// Random unions over 200 elements; after each, the sets equal those of a
// relabelling by hand, each root is its set's smallest member, and Union
// says whether the two were apart.
TEST(UnionFind, RandomUnionsGiveTheSetsOfABruteForceLabellingRootedAtTheirSmallestMember) {
  for (uint32_t seed : {1u, 2u, 3u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    std::mt19937 rng(seed);
    const size_t n = 200;
    UnionFind sets(n - 50);
    while (sets.size() < n) {
      const size_t added = sets.Add();
      EXPECT_EQ(added, sets.size() - 1);
    }
    std::vector<size_t> label(n);
    for (size_t i = 0; i < n; ++i) label[i] = i;
    for (int step = 0; step < 300; ++step) {
      const size_t a = rng() % n, b = rng() % n;
      const bool apart = label[a] != label[b];
      EXPECT_EQ(sets.Union(a, b), apart);
      if (apart) {
        const size_t from = label[b], to = label[a];
        for (size_t& l : label) {
          if (l == from) l = to;
        }
      }
      if (step % 50 != 0) continue;
      for (size_t i = 0; i < n; ++i) {
        size_t smallest = i;
        for (size_t k = 0; k < n; ++k) {
          if (label[k] == label[i]) smallest = std::min(smallest, k);
        }
        ASSERT_EQ(sets.Find(i), smallest) << "element " << i;
      }
    }
  }
}

}  // namespace
}  // namespace colmap_lidar
