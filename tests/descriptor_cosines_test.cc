// The image check's descriptor product (sfm/descriptor_cosines.h) against a
// product in double, for sizes that are and are not multiples of the
// processor's vector width, on whichever code this machine runs.
#include "sfm/descriptor_cosines.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace colmap_lidar {
namespace {

// n unit columns of 128 non-negative entries, as SIFT descriptors are.
std::vector<float> UnitColumns(int64_t n, std::mt19937* rng) {
  std::uniform_real_distribution<float> uniform(0, 1);
  std::vector<float> columns(static_cast<size_t>(n) * 128);
  for (int64_t c = 0; c < n; ++c) {
    double sq = 0;
    for (int e = 0; e < 128; ++e) {
      const float v = uniform(*rng);
      columns[static_cast<size_t>(c * 128 + e)] = v;
      sq += static_cast<double>(v) * v;
    }
    for (int e = 0; e < 128; ++e) {
      columns[static_cast<size_t>(c * 128 + e)] /= static_cast<float>(std::sqrt(sq));
    }
  }
  return columns;
}

TEST(DescriptorCosines, EqualsTheProductInDoubleForAnySize) {
  std::mt19937 rng(3);
  for (const auto& [rows, cols] : std::vector<std::pair<int64_t, int64_t>>{
           {1, 1}, {7, 13}, {37, 53}, {512, 600}, {600, 9}}) {
    SCOPED_TRACE(std::to_string(rows) + " x " + std::to_string(cols) +
                 (DescriptorCosinesUseAvx2() ? " (AVX2)" : " (portable)"));
    const std::vector<float> a = UnitColumns(rows, &rng), b = UnitColumns(cols, &rng);
    std::vector<double> reference(static_cast<size_t>(rows * cols));
    for (int64_t c = 0; c < cols; ++c) {
      for (int64_t r = 0; r < rows; ++r) {
        double dot = 0;
        for (int e = 0; e < 128; ++e) {
          dot += static_cast<double>(a[static_cast<size_t>(r * 128 + e)]) *
                 b[static_cast<size_t>(c * 128 + e)];
        }
        reference[static_cast<size_t>(c * rows + r)] = dot;
      }
    }
    for (const bool portable : {false, true}) {
      SCOPED_TRACE(portable ? "portable code" : "DescriptorCosines");
      std::vector<float> out(reference.size(), -7.0f);
      if (portable) {
        DescriptorCosinesPortable(a.data(), rows, b.data(), cols, out.data());
      } else {
        DescriptorCosines(a.data(), rows, b.data(), cols, out.data());
      }
      double worst = 0;
      for (size_t k = 0; k < out.size(); ++k) {
        worst = std::max(worst, std::abs(out[k] - reference[k]));
      }
      // Unit vectors of non-negative entries: cosines in (0, 1], float sums
      // of 128 terms good to a few 1e-7.
      EXPECT_LT(worst, 2e-6);
    }
  }
}

TEST(DescriptorCosines, AColumnAgainstItselfIsOne) {
  std::mt19937 rng(4);
  const std::vector<float> a = UnitColumns(40, &rng);
  std::vector<float> out(40 * 40);
  DescriptorCosines(a.data(), 40, a.data(), 40, out.data());
  for (int k = 0; k < 40; ++k) EXPECT_NEAR(out[static_cast<size_t>(k * 40 + k)], 1.0f, 1e-6f);
}

}  // namespace
}  // namespace colmap_lidar
