// Compiled with -mavx2 -mfma (sfm/CMakeLists.txt) and called only where the
// processor has them (descriptor_cosines.cc). EIGEN_MAX_ALIGN_BYTES is held
// at 16, as in every other file, so that the Eigen code shared with them
// (allocation) behaves the same; the maps below are unaligned.
#include <cstdint>

#include <Eigen/Core>

namespace colmap_lidar {

void DescriptorCosinesAvx2(const float* a, int64_t rows, const float* b, int64_t cols,
                           float* out) {
  const Eigen::Map<const Eigen::MatrixXf> a_map(a, 128, rows);
  const Eigen::Map<const Eigen::MatrixXf> b_map(b, 128, cols);
  Eigen::Map<Eigen::MatrixXf> out_map(out, rows, cols);
  out_map.noalias() = a_map.transpose() * b_map;
}

}  // namespace colmap_lidar
