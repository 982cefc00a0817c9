#include "lidar/point_cloud.h"

#include <cmath>
#include <fstream>

#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

void WriteFloats(const std::string& path, const std::vector<float>& values) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float));
}

TEST(PointCloud, KittiScanReadsPointsAndDropsNonFinite) {
  test::TempDir dir;
  const std::string path = dir.File("000000.bin");
  WriteFloats(path, {1, 2, 3, 0.5f, NAN, 0, 0, 0.1f, 4, 5, 6, 0.7f, 0, INFINITY, 1, 0.2f});
  ScanReadStats stats;
  const PointCloud cloud = ReadKittiScan(path, &stats);
  EXPECT_EQ(stats.num_records, 4u);
  EXPECT_EQ(stats.num_non_finite, 2u);
  ASSERT_EQ(cloud.size(), 2u);
  EXPECT_EQ(cloud.points[1], Eigen::Vector3d(4, 5, 6));
  EXPECT_FLOAT_EQ(cloud.intensities[1], 0.7f);
}

TEST(PointCloud, TruncatedKittiScanNamesTheFile) {
  test::TempDir dir;
  const std::string path = dir.File("cut.bin");
  WriteFloats(path, {1, 2, 3, 0.5f, 4, 5});
  try {
    ReadKittiScan(path);
    FAIL() << "accepted a truncated scan";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos);
  }
  EXPECT_THROW(ReadKittiScan(dir.File("absent.bin")), std::runtime_error);
}

TEST(PointCloud, TransformMovesEveryPoint) {
  PointCloud cloud;
  cloud.points = {{1, 0, 0}, {0, 2, 0}};
  Eigen::Isometry3d world_from_lidar = Eigen::Isometry3d::Identity();
  world_from_lidar.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).matrix();
  world_from_lidar.translation() = Eigen::Vector3d(10, 0, 1);
  const PointCloud moved = TransformPointCloud(cloud, world_from_lidar);
  EXPECT_LT((moved.points[0] - Eigen::Vector3d(10, 1, 1)).norm(), 1e-12);
  EXPECT_LT((moved.points[1] - Eigen::Vector3d(8, 0, 1)).norm(), 1e-12);
}

TEST(PointCloud, EmptyCloudStaysEmpty) {
  PointCloud cloud;
  EXPECT_EQ(RemoveNonFinitePoints(&cloud), 0u);
  EXPECT_EQ(TransformPointCloud(cloud, Eigen::Isometry3d::Identity()).size(), 0u);
}

}  // namespace
}  // namespace colmap_lidar
