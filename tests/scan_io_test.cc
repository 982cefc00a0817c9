#include "lidar/scan_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>

#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

// Appends the bytes of `value` (little-endian on the test hosts).
template <typename T>
void Append(std::string* data, T value) {
  data->append(reinterpret_cast<const char*>(&value), sizeof(T));
}

PointCloud ExampleCloud() {
  PointCloud cloud;
  cloud.points = {{1.5, -2.25, 3.125}, {0.1, 0.2, 0.3}, {-1e3, 12345.678, 1e-4}};
  cloud.intensities = {0.5f, 7.f, 0.125f};
  return cloud;
}

// Points and intensities equal `expected` at float precision.
void ExpectCloudsEqualAsFloat(const PointCloud& expected, const PointCloud& actual) {
  ASSERT_EQ(actual.size(), expected.size());
  ASSERT_EQ(actual.intensities.size(), expected.size());
  for (size_t i = 0; i < expected.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(actual.points[i][k], static_cast<float>(expected.points[i][k])) << i << " " << k;
    }
    EXPECT_EQ(actual.intensities[i], expected.intensities[i]) << i;
  }
}

// `read` throws std::runtime_error naming `path` and containing `phrase`.
void ExpectFailure(const std::function<void()>& read, const std::string& path,
                   const std::string& phrase) {
  try {
    read();
    ADD_FAILURE() << "no error for " << path << ", expected '" << phrase << "'";
  } catch (const std::runtime_error& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.find(path), 0u) << message;
    EXPECT_NE(message.find(phrase), std::string::npos) << message;
  }
}

void ExpectScanFailure(const std::string& path, const std::string& contents,
                       const std::string& phrase) {
  test::WriteStringToFile(path, contents);
  ExpectFailure([&] { ReadScan(path); }, path, phrase);
}

const char kPcdXyzHeader[] =
    "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
    "WIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n";

TEST(ScanIo, PcdBinaryRoundTrip) {
  test::TempDir dir;
  const std::string path = dir.File("scan.pcd");
  WritePcd(path, ExampleCloud(), PcdEncoding::kBinary);
  ScanReadStats stats;
  ExpectCloudsEqualAsFloat(ExampleCloud(), ReadPcd(path, &stats));
  EXPECT_EQ(stats.num_records, 3u);
  EXPECT_EQ(stats.num_non_finite, 0u);
}

TEST(ScanIo, PcdAsciiRoundTrip) {
  test::TempDir dir;
  const std::string path = dir.File("scan.pcd");
  WritePcd(path, ExampleCloud(), PcdEncoding::kAscii);
  ExpectCloudsEqualAsFloat(ExampleCloud(), ReadPcd(path));
}

// Fields of mixed TYPE/SIZE/COUNT around x y z intensity, as PCL writes for
// e.g. Ouster or Velodyne drivers: the extra fields are skipped.
const char kPcdMixedFields[] =
    "FIELDS rgb x y z normal intensity ring t\n"
    "SIZE 4 4 4 8 4 2 1 2\n"
    "TYPE U F F F F U U I\n"
    "COUNT 1 1 1 1 3 1 1 1\n"
    "WIDTH 2\nHEIGHT 1\nPOINTS 2\n";

TEST(ScanIo, PcdBinaryWithExtraFieldsOfMixedTypes) {
  test::TempDir dir;
  const std::string path = dir.File("mixed.pcd");
  std::string file = std::string("# .PCD v.6\nVERSION .6\n") + kPcdMixedFields + "DATA binary\n";
  for (int i = 0; i < 2; ++i) {
    Append<uint32_t>(&file, 0xff00ffu);
    Append<float>(&file, 1.5f + i);
    Append<float>(&file, -2.f);
    Append<double>(&file, 0.1 * (i + 1));
    for (int k = 0; k < 3; ++k) Append<float>(&file, 9.f);
    Append<uint16_t>(&file, static_cast<uint16_t>(1000 + i));
    Append<uint8_t>(&file, static_cast<uint8_t>(i));
    Append<int16_t>(&file, -7);
  }
  test::WriteStringToFile(path, file);
  const PointCloud cloud = ReadPcd(path);
  ASSERT_EQ(cloud.size(), 2u);
  EXPECT_EQ(cloud.points[0], Eigen::Vector3d(1.5, -2, 0.1));
  EXPECT_EQ(cloud.points[1], Eigen::Vector3d(2.5, -2, 0.2));
  ASSERT_EQ(cloud.intensities.size(), 2u);
  EXPECT_EQ(cloud.intensities[0], 1000.f);
  EXPECT_EQ(cloud.intensities[1], 1001.f);
}

TEST(ScanIo, PcdAsciiWithExtraFieldsOfMixedTypes) {
  test::TempDir dir;
  const std::string path = dir.File("mixed.pcd");
  test::WriteStringToFile(path, std::string("VERSION 0.7\n") + kPcdMixedFields +
                                    "DATA ascii\n"
                                    "16711935 1.5 -2 0.1 9 9 9 1000 0 -7\r\n"
                                    "\n"
                                    "16711935 2.5 -2 0.2 9 9 9 1001 1 -7\n");
  const PointCloud cloud = ReadPcd(path);
  ASSERT_EQ(cloud.size(), 2u);
  EXPECT_EQ(cloud.points[1], Eigen::Vector3d(2.5, -2, 0.2));
  EXPECT_EQ(cloud.intensities[1], 1001.f);
}

TEST(ScanIo, PcdWithoutIntensityHasNoIntensities) {
  test::TempDir dir;
  const std::string path = dir.File("xyz.pcd");
  test::WriteStringToFile(path, std::string(kPcdXyzHeader) + "DATA ascii\n1 2 3\n4 5 6\n");
  const PointCloud cloud = ReadPcd(path);
  ASSERT_EQ(cloud.size(), 2u);
  EXPECT_EQ(cloud.points[1], Eigen::Vector3d(4, 5, 6));
  EXPECT_TRUE(cloud.intensities.empty());
}

TEST(ScanIo, PlyAsciiWithExtraPropertiesAndFaces) {
  test::TempDir dir;
  const std::string path = dir.File("mesh.ply");
  test::WriteStringToFile(path,
                          "ply\nformat ascii 1.0\ncomment hand-written\n"
                          "element vertex 3\n"
                          "property float x\nproperty float y\nproperty float z\n"
                          "property uchar red\nproperty float intensity\n"
                          "property list uchar int extra\n"
                          "element face 1\nproperty list uchar int vertex_indices\n"
                          "end_header\n"
                          "1 2 3 255 0.5 2 7 8\n"
                          "4 5 6 0 1.5 0\n"
                          "-1 -2 -3.5 10 2 1 9\n"
                          "3 0 1 2\n");
  ScanReadStats stats;
  const PointCloud cloud = ReadPly(path, &stats);
  EXPECT_EQ(stats.num_records, 3u);
  ASSERT_EQ(cloud.size(), 3u);
  EXPECT_EQ(cloud.points[0], Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(cloud.points[2], Eigen::Vector3d(-1, -2, -3.5));
  ASSERT_EQ(cloud.intensities.size(), 3u);
  EXPECT_EQ(cloud.intensities[1], 1.5f);
}

TEST(ScanIo, PlyBinaryWithDoublesListsAndAnElementBeforeTheVertices) {
  test::TempDir dir;
  const std::string path = dir.File("mesh.ply");
  std::string file =
      "ply\nformat binary_little_endian 1.0\n"
      "element face 2\nproperty list uchar int vertex_indices\nproperty short flags\n"
      "element vertex 2\n"
      "property double x\nproperty double y\nproperty double z\n"
      "property ushort intensity\nproperty list int float weights\nproperty uchar tag\n"
      "element edge 1\nproperty int a\n"
      "end_header\n";
  Append<uint8_t>(&file, 3);
  for (int32_t v : {0, 1, 1}) Append<int32_t>(&file, v);
  Append<int16_t>(&file, 5);
  Append<uint8_t>(&file, 0);
  Append<int16_t>(&file, 6);
  for (int i = 0; i < 2; ++i) {
    Append<double>(&file, 0.1 + i);
    Append<double>(&file, 0.2);
    Append<double>(&file, 0.3);
    Append<uint16_t>(&file, static_cast<uint16_t>(40 + i));
    Append<int32_t>(&file, i);
    for (int k = 0; k < i; ++k) Append<float>(&file, 1.f);
    Append<uint8_t>(&file, 200);
  }
  Append<int32_t>(&file, 0);
  test::WriteStringToFile(path, file);
  const PointCloud cloud = ReadPly(path);
  ASSERT_EQ(cloud.size(), 2u);
  EXPECT_EQ(cloud.points[0], Eigen::Vector3d(0.1, 0.2, 0.3));
  EXPECT_EQ(cloud.points[1], Eigen::Vector3d(1.1, 0.2, 0.3));
  EXPECT_EQ(cloud.intensities[1], 41.f);
}

TEST(ScanIo, PlyRoundTripBinaryAndAscii) {
  test::TempDir dir;
  for (const bool binary : {true, false}) {
    const std::string path = dir.File(binary ? "binary.ply" : "ascii.ply");
    WritePly(path, ExampleCloud(), binary);
    ExpectCloudsEqualAsFloat(ExampleCloud(), ReadPly(path));
  }
}

// A coloured cloud (the mapper's merged cloud): red green blue and seen
// after intensity, read back as written, binary and ascii; the header
// declares them as uchar; the binary record is 20 bytes (4 floats, 4 uchar).
TEST(ScanIo, PlyColoursAndSeenFlagRoundTrip) {
  test::TempDir dir;
  PointCloud cloud = ExampleCloud();
  cloud.colors = {Rgb(255, 0, 7), Rgb(1, 128, 254), Rgb(128, 128, 128)};
  cloud.seen = {1, 1, 0};
  for (const bool binary : {true, false}) {
    const std::string path = dir.File(binary ? "binary.ply" : "ascii.ply");
    WritePly(path, cloud, binary);
    const std::string text = test::ReadFileToString(path);
    EXPECT_NE(text.find("property float intensity\nproperty uchar red\nproperty uchar green\n"
                        "property uchar blue\nproperty uchar seen\nend_header\n"),
              std::string::npos);
    if (binary) EXPECT_EQ(text.size() - (text.find("end_header\n") + 11), 3u * 20);
    const PointCloud read = ReadPly(path);
    ExpectCloudsEqualAsFloat(cloud, read);
    ASSERT_TRUE(read.has_colors());
    for (size_t i = 0; i < 3; ++i) {
      EXPECT_EQ(read.colors[i], cloud.colors[i]) << i;
      EXPECT_EQ(read.seen[i], cloud.seen[i]) << i;
    }
  }
  // Without colours nothing changes: no colour properties.
  WritePly(dir.File("plain.ply"), ExampleCloud());
  EXPECT_EQ(test::ReadFileToString(dir.File("plain.ply")).find("red"), std::string::npos);
  EXPECT_FALSE(ReadPly(dir.File("plain.ply")).has_colors());
}

TEST(ScanIo, WritersWriteIntensityZeroForCloudsWithoutIntensities) {
  test::TempDir dir;
  PointCloud cloud = ExampleCloud();
  cloud.intensities.clear();
  WritePly(dir.File("a.ply"), cloud);
  WritePcd(dir.File("a.pcd"), cloud);
  for (const PointCloud& read : {ReadPly(dir.File("a.ply")), ReadPcd(dir.File("a.pcd"))}) {
    ASSERT_EQ(read.intensities.size(), 3u);
    EXPECT_EQ(read.intensities[2], 0.f);
  }
}

TEST(ScanIo, NonFinitePointsAreDroppedAndCounted) {
  test::TempDir dir;
  PointCloud cloud = ExampleCloud();
  cloud.points.emplace_back(NAN, 0, 0);
  cloud.points.emplace_back(0, INFINITY, 0);
  cloud.points.emplace_back(0, 0, -INFINITY);
  cloud.intensities.insert(cloud.intensities.end(), {1.f, 2.f, 3.f});
  WritePcd(dir.File("binary.pcd"), cloud, PcdEncoding::kBinary);
  WritePcd(dir.File("ascii.pcd"), cloud, PcdEncoding::kAscii);
  WritePly(dir.File("binary.ply"), cloud, true);
  WritePly(dir.File("ascii.ply"), cloud, false);
  for (const char* name : {"binary.pcd", "ascii.pcd", "binary.ply", "ascii.ply"}) {
    ScanReadStats stats;
    const PointCloud read = ReadScan(dir.File(name), &stats);
    EXPECT_EQ(stats.num_records, 6u) << name;
    EXPECT_EQ(stats.num_non_finite, 3u) << name;
    ExpectCloudsEqualAsFloat(ExampleCloud(), read);
  }
}

TEST(ScanIo, TruncatedBinaryPcdSaysHowManyPointsItHolds) {
  test::TempDir dir;
  const std::string path = dir.File("cut.pcd");
  WritePcd(path, ExampleCloud());
  std::string file = test::ReadFileToString(path);
  file.resize(file.size() - 5);
  ExpectScanFailure(path, file, "truncated: header says 3 points, file holds 2");
}

TEST(ScanIo, TruncatedAsciiPcdAndPlyFail) {
  test::TempDir dir;
  ExpectScanFailure(dir.File("cut.pcd"), std::string(kPcdXyzHeader) + "DATA ascii\n1 2 3\n",
                    "truncated: header says 2 points, file holds 1");
  WritePly(dir.File("full.ply"), ExampleCloud());
  std::string file = test::ReadFileToString(dir.File("full.ply"));
  file.resize(file.size() - 1);
  ExpectScanFailure(dir.File("cut.ply"), file, "truncated: header says 3 points, file holds 2");
}

// Counts from a header are checked before any arithmetic with them: a
// product that would wrap fails, and a binary file must hold the records
// its header announces before they are read (a 300-byte file declaring 20 M
// points with COUNTs whose byte size wrapped to 0 used to read 914 MB of
// points out of nothing).
TEST(ScanIo, HeaderCountsThatWouldOverflowOrOutgrowTheFileFail) {
  test::TempDir dir;
  // COUNT * SIZE wraps to 0 (2^62 * 4).
  ExpectScanFailure(dir.File("wrap.pcd"),
                    "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                    "COUNT 4611686018427387904 4611686018427387904 4611686018427387904\n"
                    "WIDTH 20000000\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 20000000\n"
                    "DATA binary\n" + std::string(24, '\0'),
                    "the count of x times its size (4611686018427387904 * 4) is too large");
  // WIDTH * HEIGHT wraps to POINTS ((2^32 + 1) * 2^32 = 2^64 + 2^32).
  ExpectScanFailure(dir.File("area.pcd"),
                    "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                    "WIDTH 4294967297\nHEIGHT 4294967296\nVIEWPOINT 0 0 0 1 0 0 0\n"
                    "POINTS 4294967296\nDATA binary\n" + std::string(24, '\0'),
                    "WIDTH*HEIGHT (4294967297 * 4294967296) is too large");
  // Far more points than bytes: refused at once, not read point by point.
  ExpectScanFailure(dir.File("many.pcd"),
                    "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                    "WIDTH 1000000000000\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
                    "POINTS 1000000000000\nDATA binary\n" + std::string(24, '\0'),
                    "truncated: header says 1000000000000 points, file holds 2");
}

// An element of no properties before the vertices (175 bytes announcing
// 10^15 empty records kept the reader busy for minutes), and an element that
// outgrows the file, fail at once.
TEST(ScanIo, PlyElementsOfNoDataOrBeyondTheFileFail) {
  test::TempDir dir;
  std::string vertices;
  for (float v : {1.f, 2.f, 3.f}) Append(&vertices, v);
  const std::string vertex_header =
      "element vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  ExpectScanFailure(dir.File("empty.ply"),
                    "ply\nformat binary_little_endian 1.0\nelement nothing 1000000000000000\n" +
                        vertex_header + vertices,
                    "element nothing has 1000000000000000 records but no properties");
  ExpectScanFailure(dir.File("beyond.ply"),
                    "ply\nformat binary_little_endian 1.0\nelement face 1000000000000\n"
                    "property list uchar int vertex_indices\n" + vertex_header + vertices,
                    "truncated: element face has 1000000000000 records, the file holds at most 12");
  // A list count past the file ends the record, it is not multiplied out.
  std::string list_data;
  Append(&list_data, static_cast<uint32_t>(0xFFFFFFFFu));
  ExpectScanFailure(dir.File("long_list.ply"),
                    "ply\nformat binary_little_endian 1.0\nelement face 1\n"
                    "property list uint double vertex_indices\n" + vertex_header + list_data +
                        vertices,
                    "truncated: element face ends after 0 of 1 records");
}

TEST(ScanIo, MalformedHeadersFail) {
  test::TempDir dir;
  ExpectScanFailure(dir.File("text.pcd"), "hello world\n", "unknown PCD header line 'hello world'");
  ExpectScanFailure(dir.File("empty.pcd"), "", "missing header line DATA");
  ExpectScanFailure(dir.File("nopoints.pcd"),
                    "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nDATA ascii\n",
                    "missing header line POINTS");
  ExpectScanFailure(dir.File("mismatch.pcd"),
                    "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nPOINTS 2\n"
                    "DATA ascii\n1 2 3\n4 5 6\n",
                    "header mismatch: POINTS 2 but WIDTH*HEIGHT 2*2");
  ExpectScanFailure(dir.File("sizes.pcd"),
                    "FIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n",
                    "3 FIELDS but 2 SIZE values");
  ExpectScanFailure(
      dir.File("type.pcd"),
      "FIELDS x y z\nSIZE 4 4 2\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n",
      "unsupported TYPE F with SIZE 2 for field z");
  ExpectScanFailure(dir.File("text.ply"), "hello\n", "missing header line 'ply'");
  ExpectScanFailure(dir.File("open.ply"), "ply\nformat ascii 1.0\nelement vertex 1\n",
                    "missing header line end_header");
  ExpectScanFailure(dir.File("noformat.ply"), "ply\nelement vertex 0\nend_header\n",
                    "missing header line format");
  ExpectScanFailure(dir.File("novertex.ply"), "ply\nformat ascii 1.0\nelement face 0\nend_header\n",
                    "no vertex element");
  ExpectScanFailure(dir.File("type.ply"),
                    "ply\nformat ascii 1.0\nelement vertex 1\nproperty real x\nend_header\n",
                    "unknown PLY property type 'real'");
}

TEST(ScanIo, MissingXFieldFails) {
  test::TempDir dir;
  ExpectScanFailure(
      dir.File("yz.pcd"),
      "FIELDS y z\nSIZE 4 4\nTYPE F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n2 3\n",
      "no x field");
  ExpectScanFailure(dir.File("yz.ply"),
                    "ply\nformat ascii 1.0\nelement vertex 1\nproperty float y\n"
                    "property float z\nend_header\n2 3\n",
                    "no x field");
}

TEST(ScanIo, MalformedNumberNamesTheLine) {
  test::TempDir dir;
  ExpectScanFailure(dir.File("bad.pcd"),
                    std::string(kPcdXyzHeader) + "DATA ascii\n1 2 3\n4 five 6\n",
                    "malformed number 'five' at line 12");
  ExpectScanFailure(dir.File("short.pcd"), std::string(kPcdXyzHeader) + "DATA ascii\n1 2 3\n4 5\n",
                    "malformed record at line 12: fewer values");
  ExpectScanFailure(dir.File("long.pcd"), std::string(kPcdXyzHeader) + "DATA ascii\n1 2 3 4\n",
                    "malformed record at line 11: more values");
}

TEST(ScanIo, ScansWithoutFinitePointsFail) {
  test::TempDir dir;
  WritePcd(dir.File("zero.pcd"), PointCloud());
  ExpectFailure([&] { ReadScan(dir.File("zero.pcd")); }, dir.File("zero.pcd"), "no finite points");
  WritePly(dir.File("zero.ply"), PointCloud());
  ExpectFailure([&] { ReadScan(dir.File("zero.ply")); }, dir.File("zero.ply"), "no finite points");
  ExpectScanFailure(dir.File("zero.bin"), "", "no finite points");

  PointCloud all_nan;
  all_nan.points = {{NAN, 0, 0}, {0, NAN, INFINITY}};
  WritePcd(dir.File("nan.pcd"), all_nan);
  ScanReadStats stats;
  ExpectFailure([&] { ReadScan(dir.File("nan.pcd"), &stats); }, dir.File("nan.pcd"),
                "no finite points (2 records, 2 non-finite)");
  EXPECT_EQ(stats.num_non_finite, 2u);

  // Issue 14, class 5: points that all coincide were a scan (of zeros, say).
  PointCloud one_place;
  one_place.points.assign(500, Eigen::Vector3d(2, 0, 1));
  one_place.points[7].x() += 0.0005;
  WritePly(dir.File("one.ply"), one_place);
  ExpectFailure([&] { ReadScan(dir.File("one.ply")); }, dir.File("one.ply"),
                "all 500 finite points lie within 1 mm of (2, 0, 1)");
  ExpectScanFailure(dir.File("zeros.bin"), std::string(16 * 40, '\0'),
                    "all 40 finite points lie within 1 mm of (0, 0, 0)");
  one_place.points[7].x() += 0.002;
  WritePly(dir.File("two.ply"), one_place);
  EXPECT_EQ(ReadScan(dir.File("two.ply")).size(), 500u);
}

TEST(ScanIo, UnsupportedEncodingsFail) {
  test::TempDir dir;
  ExpectScanFailure(dir.File("packed.pcd"), std::string(kPcdXyzHeader) + "DATA binary_compressed\n",
                    "unsupported DATA binary_compressed");
  ExpectScanFailure(dir.File("big.ply"),
                    "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty float x\n"
                    "property float y\nproperty float z\nend_header\n",
                    "unsupported PLY format binary_big_endian");
  ExpectScanFailure(dir.File("scan.xyz"), "1 2 3\n", "unknown scan extension '.xyz'");
  ExpectScanFailure(dir.File("scan"), "1 2 3\n", "unknown scan extension ''");
}

TEST(ScanIo, ReadScanDispatchesOnTheExtension) {
  test::TempDir dir;
  WritePcd(dir.File("a.PCD"), ExampleCloud());
  WritePly(dir.File("a.ply"), ExampleCloud());
  std::string kitti;
  for (size_t i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k)
      Append<float>(&kitti, static_cast<float>(ExampleCloud().points[i][k]));
    Append<float>(&kitti, ExampleCloud().intensities[i]);
  }
  test::WriteStringToFile(dir.File("a.bin"), kitti);
  for (const char* name : {"a.PCD", "a.ply", "a.bin"}) {
    ScanReadStats stats;
    ExpectCloudsEqualAsFloat(ExampleCloud(), ReadScan(dir.File(name), &stats));
    EXPECT_EQ(stats.num_records, 3u) << name;
  }
  // The content, not a guess, decides: a PLY file named .pcd is rejected.
  test::WriteStringToFile(dir.File("b.pcd"), test::ReadFileToString(dir.File("a.ply")));
  ExpectFailure([&] { ReadScan(dir.File("b.pcd")); }, dir.File("b.pcd"),
                "unknown PCD header line 'ply'");
}

}  // namespace
}  // namespace colmap_lidar
