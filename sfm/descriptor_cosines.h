// The image check's one heavy product: the cosines between two sets of unit
// SIFT descriptors, each a column-major 128 x n float matrix (one column per
// keypoint). With 2000 keypoints an image and each image compared with
// itself and six other stations' images, it is most of the validation's time
// (sfm/image_consistency.h).
#pragma once

#include <cstdint>

namespace colmap_lidar {

// out = a^T * b: a is 128 x rows and b is 128 x cols (column-major, as
// Eigen::MatrixXf stores them), out is rows x cols (column-major). Where the
// compiler could build it and the processor has AVX2 and FMA (checked once,
// at the first call), an Eigen product compiled for them; elsewhere the same
// product in portable code. The two differ by float rounding only.
void DescriptorCosines(const float* a, int64_t rows, const float* b, int64_t cols, float* out);

// Whether DescriptorCosines uses the AVX2 and FMA code on this machine.
bool DescriptorCosinesUseAvx2();

// The portable code alone (what DescriptorCosines runs without AVX2), for
// tests on machines that have it.
void DescriptorCosinesPortable(const float* a, int64_t rows, const float* b, int64_t cols,
                               float* out);

}  // namespace colmap_lidar
