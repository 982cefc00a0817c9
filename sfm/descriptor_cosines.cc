#include "sfm/descriptor_cosines.h"

#include <cstddef>

namespace colmap_lidar {

#ifdef COLMAP_LIDAR_HAVE_AVX2_COSINES
// In descriptor_cosines_avx2.cc, the one file compiled with -mavx2 -mfma.
void DescriptorCosinesAvx2(const float* a, int64_t rows, const float* b, int64_t cols,
                           float* out);
#endif

namespace {

constexpr int kDimension = 128;

}  // namespace

// Plain loops, without Eigen: the AVX2 file's Eigen product must be the only
// instantiation of Eigen's float kernels in the program, so that the linker
// cannot pick its code for a processor without AVX2.
void DescriptorCosinesPortable(const float* a, int64_t rows, const float* b, int64_t cols,
                               float* out) {
  for (int64_t c = 0; c < cols; ++c) {
    const float* bc = b + c * kDimension;
    for (int64_t r = 0; r < rows; ++r) {
      const float* ar = a + r * kDimension;
      float dot = 0;
      for (int e = 0; e < kDimension; ++e) dot += ar[e] * bc[e];
      out[c * rows + r] = dot;
    }
  }
}

bool DescriptorCosinesUseAvx2() {
#ifdef COLMAP_LIDAR_HAVE_AVX2_COSINES
  static const bool use = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return use;
#else
  return false;
#endif
}

void DescriptorCosines(const float* a, int64_t rows, const float* b, int64_t cols, float* out) {
  if (rows <= 0 || cols <= 0) return;
#ifdef COLMAP_LIDAR_HAVE_AVX2_COSINES
  if (DescriptorCosinesUseAvx2()) {
    DescriptorCosinesAvx2(a, rows, b, cols, out);
    return;
  }
#endif
  DescriptorCosinesPortable(a, rows, b, cols, out);
}

}  // namespace colmap_lidar
