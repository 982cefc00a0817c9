// The relative-motion table read back (ReadRelativeMotionsCsv): what
// WriteRelativeMotionsCsv wrote comes back exactly; broken tables are named.
#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "sfm/relative_motions.h"
#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

using test::TempDir;
using ::testing::HasSubstr;

const char* const kHeader =
    "station_i,station_j,view_type,num_correspondences,num_inliers,qw,qx,qy,qz,tx,ty,tz\n";

TEST(RelativeMotionsCsv, WhatIsWrittenIsReadBack) {
  TempDir dir;
  StationSet stations;
  for (const char* name : {"a", "b", "c"}) stations.stations.push_back({name, 1, 2, ""});
  std::vector<StationPairMotion> motions(2);
  motions[0].station_i = 0;
  motions[0].station_j = 1;
  motions[0].motion.view_type = ViewType::kIKL;
  motions[0].motion.num_correspondences = 57;
  motions[0].motion.num_inliers = 41;
  motions[0].motion.left_j_from_left_i =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized())),
              Eigen::Vector3d(-1.25, 0.5, 1e-3));
  motions[1].station_i = 0;
  motions[1].station_j = 2;
  motions[1].motion.left_j_from_left_i =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(-2.9, Eigen::Vector3d::UnitY())),
              Eigen::Vector3d(3, -4, 5));
  WriteRelativeMotionsCsv(dir.File("m.csv"), stations, motions);
  const std::vector<RelativeMotionRecord> read = ReadRelativeMotionsCsv(dir.File("m.csv"));
  ASSERT_EQ(read.size(), 2u);
  EXPECT_EQ(read[0].station_i, "a");
  EXPECT_EQ(read[0].station_j, "b");
  EXPECT_EQ(read[0].view_type, "3view_ikl");
  EXPECT_EQ(read[0].num_correspondences, 57);
  EXPECT_EQ(read[0].num_inliers, 41);
  EXPECT_EQ(read[1].view_type, "4view");
  for (size_t k = 0; k < 2; ++k) {
    const Rigid3d& expected = motions[k].motion.left_j_from_left_i;
    EXPECT_LT(RotationDistanceDeg(read[k].left_j_from_left_i.rotation, expected.rotation), 1e-9);
    EXPECT_LT((read[k].left_j_from_left_i.translation - expected.translation).norm(), 1e-12);
  }
}

TEST(RelativeMotionsCsv, BrokenTablesAreNamedWithTheLine) {
  TempDir dir;
  auto error_of = [&](const std::string& text) {
    test::WriteStringToFile(dir.File("m.csv"), text);
    try {
      ReadRelativeMotionsCsv(dir.File("m.csv"));
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string row = "a,b,4view,10,9,1,0,0,0,1,2,3\n";
  EXPECT_THAT(error_of("x,y\n" + row), HasSubstr("m.csv: not a relative-motion table"));
  EXPECT_THAT(error_of(kHeader + std::string("a,b,4view,10,9,1,0,0\n")),
              HasSubstr("m.csv:2: 8 fields, expected 12"));
  EXPECT_THAT(error_of(kHeader + row + "a,c,4view,10,9,1,0,0,0,1,2,zz\n"),
              HasSubstr("m.csv:3: field 12 'zz' is not a finite number"));
  EXPECT_THAT(error_of(kHeader + std::string("a,c,4view,10,9,1,0,0,0,nan,2,3\n")),
              HasSubstr("'nan' is not a finite number"));
  EXPECT_THAT(error_of(kHeader + std::string("a,c,4view,10,9,2,0,0,0,1,2,3\n")),
              HasSubstr("is not a rotation"));
  EXPECT_THAT(error_of(kHeader + std::string("a,a,4view,10,9,1,0,0,0,1,2,3\n")),
              HasSubstr("station a is paired with itself"));
  EXPECT_THAT(error_of(kHeader + row + "b,a,4view,10,9,1,0,0,0,1,2,3\n"),
              HasSubstr("m.csv:3: pair b-a is listed twice"));
  // Issue 14: counts out of an int's range were cast (undefined; found by
  // csv_fuzzer), fractions and more inliers than correspondences taken.
  EXPECT_THAT(error_of(kHeader + std::string("a,c,4view,27916900000,9,1,0,0,0,1,2,3\n")),
              HasSubstr("m.csv:2: field 4 '27916900000' is not a count"));
  EXPECT_THAT(error_of(kHeader + std::string("a,c,4view,10,-1,1,0,0,0,1,2,3\n")),
              HasSubstr("field 5 '-1' is not a count"));
  EXPECT_THAT(error_of(kHeader + std::string("a,c,4view,10,2.5,1,0,0,0,1,2,3\n")),
              HasSubstr("field 5 '2.5' is not a count"));
  EXPECT_THAT(error_of(kHeader + std::string("a,c,4view,10,11,1,0,0,0,1,2,3\n")),
              HasSubstr("m.csv:2: 11 inliers of 10 correspondences"));
  EXPECT_THAT(error_of(kHeader + row), HasSubstr("no error"));
  EXPECT_THROW(ReadRelativeMotionsCsv(dir.File("absent.csv")), std::runtime_error);
  // A slightly unnormalised quaternion (rounded digits) is accepted, normalised.
  test::WriteStringToFile(dir.File("m.csv"), kHeader + std::string("a,b,4view,1,1,1.001,0,0,0,0,0,0\n"));
  EXPECT_NEAR(ReadRelativeMotionsCsv(dir.File("m.csv"))[0].left_j_from_left_i.rotation.norm(), 1.0,
              1e-12);
}

}  // namespace
}  // namespace colmap_lidar
