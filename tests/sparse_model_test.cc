#include "colmap_ext/sparse_model.h"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;
using ::testing::AllOf;
using ::testing::HasSubstr;

uint64_t Bits(double value) {
  uint64_t bits;
  std::memcpy(&bits, &value, sizeof(bits));
  return bits;
}

// Doubles are compared bit for bit: round trips must be lossless.
void ExpectSameDouble(double a, double b, const std::string& what) {
  EXPECT_EQ(Bits(a), Bits(b)) << what << ": " << a << " vs " << b;
}

void ExpectSameRigid(const Rigid3d& a, const Rigid3d& b,
                     const std::string& what) {
  for (int i = 0; i < 7; ++i) {
    ExpectSameDouble(a.ToParams()[i], b.ToParams()[i],
                     what + " param " + std::to_string(i));
  }
}

void ExpectModelsEqual(const SparseModel& a, const SparseModel& b) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (auto ia = a.cameras.begin(), ib = b.cameras.begin();
       ia != a.cameras.end(); ++ia, ++ib) {
    const std::string what = "camera " + std::to_string(ia->first);
    ASSERT_EQ(ia->first, ib->first);
    EXPECT_EQ(ia->second.camera_id, ib->second.camera_id) << what;
    EXPECT_EQ(ia->second.model_id, ib->second.model_id) << what;
    EXPECT_EQ(ia->second.width, ib->second.width) << what;
    EXPECT_EQ(ia->second.height, ib->second.height) << what;
    EXPECT_EQ(ia->second.has_prior_focal_length,
              ib->second.has_prior_focal_length)
        << what;
    ASSERT_EQ(ia->second.params.size(), ib->second.params.size()) << what;
    for (size_t i = 0; i < ia->second.params.size(); ++i) {
      ExpectSameDouble(ia->second.params[i], ib->second.params[i], what);
    }
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (auto ia = a.images.begin(), ib = b.images.begin(); ia != a.images.end();
       ++ia, ++ib) {
    const std::string what = "image " + std::to_string(ia->first);
    ASSERT_EQ(ia->first, ib->first);
    EXPECT_EQ(ia->second.image_id, ib->second.image_id) << what;
    EXPECT_EQ(ia->second.camera_id, ib->second.camera_id) << what;
    EXPECT_EQ(ia->second.name, ib->second.name) << what;
    ExpectSameRigid(ia->second.cam_from_world, ib->second.cam_from_world, what);
    ASSERT_EQ(ia->second.points2D.size(), ib->second.points2D.size()) << what;
    for (size_t i = 0; i < ia->second.points2D.size(); ++i) {
      const Point2D& pa = ia->second.points2D[i];
      const Point2D& pb = ib->second.points2D[i];
      ExpectSameDouble(pa.xy.x(), pb.xy.x(), what + " x");
      ExpectSameDouble(pa.xy.y(), pb.xy.y(), what + " y");
      EXPECT_EQ(pa.point3D_id, pb.point3D_id) << what;
    }
  }
  ASSERT_EQ(a.points3D.size(), b.points3D.size());
  for (auto ia = a.points3D.begin(), ib = b.points3D.begin();
       ia != a.points3D.end(); ++ia, ++ib) {
    const std::string what = "point3D " + std::to_string(ia->first);
    ASSERT_EQ(ia->first, ib->first);
    for (int i = 0; i < 3; ++i) {
      ExpectSameDouble(ia->second.xyz[i], ib->second.xyz[i], what);
    }
    EXPECT_EQ(ia->second.color, ib->second.color) << what;
    ExpectSameDouble(ia->second.error, ib->second.error, what);
    ASSERT_EQ(ia->second.track.size(), ib->second.track.size()) << what;
    for (size_t i = 0; i < ia->second.track.size(); ++i) {
      EXPECT_EQ(ia->second.track[i].image_id, ib->second.track[i].image_id);
      EXPECT_EQ(ia->second.track[i].point2D_idx,
                ib->second.track[i].point2D_idx);
    }
  }
  ASSERT_EQ(a.rigs.size(), b.rigs.size());
  for (size_t r = 0; r < a.rigs.size(); ++r) {
    const std::string what = "rig " + std::to_string(a.rigs[r].rig_id);
    EXPECT_EQ(a.rigs[r].rig_id, b.rigs[r].rig_id);
    EXPECT_EQ(a.rigs[r].ref_camera_id, b.rigs[r].ref_camera_id) << what;
    ASSERT_EQ(a.rigs[r].sensors.size(), b.rigs[r].sensors.size()) << what;
    for (size_t i = 0; i < a.rigs[r].sensors.size(); ++i) {
      const RigSensor& sa = a.rigs[r].sensors[i];
      const RigSensor& sb = b.rigs[r].sensors[i];
      EXPECT_EQ(sa.camera_id, sb.camera_id) << what;
      EXPECT_EQ(sa.has_pose, sb.has_pose) << what;
      if (sa.has_pose)
        ExpectSameRigid(sa.sensor_from_rig, sb.sensor_from_rig, what);
    }
  }
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (size_t f = 0; f < a.frames.size(); ++f) {
    const std::string what = "frame " + std::to_string(a.frames[f].frame_id);
    EXPECT_EQ(a.frames[f].frame_id, b.frames[f].frame_id);
    EXPECT_EQ(a.frames[f].rig_id, b.frames[f].rig_id) << what;
    ExpectSameRigid(a.frames[f].rig_from_world, b.frames[f].rig_from_world,
                    what);
    EXPECT_EQ(a.frames[f].image_ids, b.frames[f].image_ids) << what;
  }
}

Eigen::Quaterniond RandomRotation(std::mt19937& rng) {
  std::normal_distribution<double> normal;
  return Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng))
      .normalized();
}

// Cameras of several models (sparse ids), images with and without points2D,
// points2D with and without 3D points, and points whose tracks reference
// them back. Consistent by construction.
SparseModel RandomModel(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  SparseModel model;

  const CameraModelId kModels[] = {
      CameraModelId::kSimplePinhole, CameraModelId::kPinhole,
      CameraModelId::kOpenCV, CameraModelId::kFullOpenCV,
      CameraModelId::kSimpleRadial};
  uint32_t camera_id = 1;
  std::vector<uint32_t> camera_ids;
  for (const CameraModelId model_id : kModels) {
    Camera camera;
    camera.camera_id = camera_id;
    camera.model_id = model_id;
    camera.width = 320 + rng() % 4000;
    camera.height = 240 + rng() % 3000;
    for (int i = 0; i < CameraModelNumParams(model_id); ++i) {
      camera.params.push_back(1000.0 * unit(rng));
    }
    model.cameras[camera_id] = camera;
    camera_ids.push_back(camera_id);
    camera_id += 2;
  }
  // Values whose text form is delicate.
  model.cameras.at(5).params.back() = -0.0;
  model.cameras.at(7).params.back() = 5e-324;

  for (uint32_t i = 0; i < 8; ++i) {
    Image image;
    image.image_id = 1 + 3 * i;
    image.camera_id = camera_ids[rng() % camera_ids.size()];
    image.name = (i % 2 == 0 ? "left/" : "right/") + std::to_string(i) + ".jpg";
    image.cam_from_world = Rigid3d(
        RandomRotation(rng),
        Eigen::Vector3d(10 * unit(rng), 10 * unit(rng), 10 * unit(rng)));
    const size_t num_points2D = i == 2 ? 0 : 5 + rng() % 35;
    for (size_t j = 0; j < num_points2D; ++j) {
      Point2D point;
      point.xy =
          Eigen::Vector2d(2000 * (unit(rng) + 1), 1500 * (unit(rng) + 1));
      image.points2D.push_back(point);
    }
    model.images[image.image_id] = image;
  }

  std::vector<uint32_t> image_ids;
  for (const auto& [image_id, image] : model.images) {
    if (!image.points2D.empty()) image_ids.push_back(image_id);
  }
  for (uint64_t k = 0; k < 60; ++k) {
    const uint64_t point3D_id = 1000000000000ull + 7 * k;
    Point3D point;
    point.xyz =
        Eigen::Vector3d(100 * unit(rng), 100 * unit(rng), 100 * unit(rng));
    for (int c = 0; c < 3; ++c) point.color[c] = static_cast<uint8_t>(rng());
    point.error = k % 5 == 0 ? -1.0 : 2 * (unit(rng) + 1);
    std::shuffle(image_ids.begin(), image_ids.end(), rng);
    const size_t track_length = 2 + rng() % 3;
    for (size_t t = 0; t < track_length; ++t) {
      Image& image = model.images.at(image_ids[t]);
      const auto idx = static_cast<uint32_t>(rng() % image.points2D.size());
      if (image.points2D[idx].HasPoint3D()) continue;
      image.points2D[idx].point3D_id = point3D_id;
      point.track.push_back({image.image_id, idx});
    }
    if (point.track.empty()) continue;
    model.points3D[point3D_id] = point;
  }
  return model;
}

// A model with two rigs and two frames on top of RandomModel.
SparseModel RandomRigModel(unsigned seed) {
  SparseModel model = RandomModel(seed);
  std::mt19937 rng(seed + 1);
  Rig rig1;
  rig1.rig_id = 1;
  rig1.ref_camera_id = 1;
  RigSensor with_pose;
  with_pose.camera_id = 3;
  with_pose.sensor_from_rig =
      Rigid3d(RandomRotation(rng), Eigen::Vector3d(0.12, -0.003, 0.01));
  RigSensor without_pose;
  without_pose.camera_id = 5;
  without_pose.has_pose = false;
  rig1.sensors = {with_pose, without_pose};
  Rig rig2;
  rig2.rig_id = 4;
  rig2.ref_camera_id = 7;
  model.rigs = {rig1, rig2};

  Frame frame1;
  frame1.frame_id = 10;
  frame1.rig_id = 1;
  frame1.rig_from_world =
      Rigid3d(RandomRotation(rng), Eigen::Vector3d(1, 2, 3));
  frame1.image_ids = {1, 4};
  Frame frame2;
  frame2.frame_id = 11;
  frame2.rig_id = 4;
  frame2.image_ids = {7};
  model.frames = {frame1, frame2};
  return model;
}

std::vector<std::string> ListFolder(const std::string& folder) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(folder)) {
    names.push_back(entry.path().filename().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::string LittleEndian32(uint32_t value) {
  std::string bytes;
  for (int i = 0; i < 4; ++i)
    bytes.push_back(static_cast<char>(value >> (8 * i)));
  return bytes;
}

// "01 00 ff" -> bytes.
std::string Hex(const std::string& hex) {
  std::istringstream in(hex);
  std::string bytes;
  unsigned value;
  while (in >> std::hex >> value) bytes.push_back(static_cast<char>(value));
  return bytes;
}

// Runs `read` and returns the message of the std::runtime_error it throws
// (fails the test if it does not throw one).
template <typename Fn>
std::string ErrorOf(Fn read) {
  try {
    read();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no std::runtime_error thrown";
  return "";
}

TEST(SparseModel, RandomModelIsConsistent) {
  const SparseModel model = RandomModel(1);
  EXPECT_NO_THROW(model.CheckConsistency());
  EXPECT_GT(model.points3D.size(), 40u);
  EXPECT_TRUE(model.images.at(7).points2D.empty());
}

TEST(SparseModel, NumObservationsSumsTrackLengths) {
  const SparseModel model = RandomModel(2);
  size_t expected = 0;
  for (const auto& [id, image] : model.images) {
    for (const Point2D& point : image.points2D) expected += point.HasPoint3D();
  }
  EXPECT_EQ(model.NumObservations(), expected);
  EXPECT_EQ(SparseModel().NumObservations(), 0u);
}

TEST(SparseModel, BinaryRoundTripIsLossless) {
  test::TempDir dir;
  const SparseModel model = RandomModel(3);
  WriteSparseModel(model, dir.File("model"), ModelFormat::kBinary);
  EXPECT_EQ(
      ListFolder(dir.File("model")),
      (std::vector<std::string>{"cameras.bin", "images.bin", "points3D.bin"}));
  const SparseModel read = ReadSparseModel(dir.File("model"));
  ExpectModelsEqual(model, read);
  EXPECT_NO_THROW(read.CheckConsistency());
}

TEST(SparseModel, TextRoundTripIsLossless) {
  test::TempDir dir;
  const SparseModel model = RandomModel(4);
  WriteSparseModel(model, dir.File("model"), ModelFormat::kText);
  EXPECT_EQ(
      ListFolder(dir.File("model")),
      (std::vector<std::string>{"cameras.txt", "images.txt", "points3D.txt"}));
  ExpectModelsEqual(model, ReadSparseModel(dir.File("model")));
  ExpectModelsEqual(model, ReadSparseModelText(dir.File("model")));
}

TEST(SparseModel, TextToBinaryToTextIsByteIdentical) {
  test::TempDir dir;
  WriteSparseModel(RandomRigModel(5), dir.File("text1"), ModelFormat::kText);
  WriteSparseModel(ReadSparseModel(dir.File("text1")), dir.File("bin"),
                   ModelFormat::kBinary);
  WriteSparseModel(ReadSparseModel(dir.File("bin")), dir.File("text2"),
                   ModelFormat::kText);
  for (const char* name : {"cameras.txt", "images.txt", "points3D.txt",
                           "rigs.txt", "frames.txt"}) {
    EXPECT_EQ(test::ReadFileToString(dir.File(std::string("text1/") + name)),
              test::ReadFileToString(dir.File(std::string("text2/") + name)))
        << name;
  }
}

TEST(SparseModel, TextFilesCarryColmapHeaders) {
  test::TempDir dir;
  const SparseModel model = RandomModel(6);
  WriteSparseModel(model, dir.path(), ModelFormat::kText);
  const std::string cameras = test::ReadFileToString(dir.File("cameras.txt"));
  EXPECT_EQ(cameras.rfind("# Camera list with one line of data per camera:\n"
                          "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
                          "# Number of cameras: 5\n",
                          0),
            0u);
  std::ostringstream mean_obs;
  mean_obs.precision(17);
  mean_obs << static_cast<double>(model.NumObservations()) / 8;
  const std::string images = test::ReadFileToString(dir.File("images.txt"));
  EXPECT_EQ(
      images.rfind("# Image list with two lines of data per image:\n"
                   "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
                   "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
                   "# Number of images: 8, mean observations per image: " +
                       mean_obs.str() + "\n",
                   0),
      0u);
  // Image 7 has no points2D: its second line is empty.
  EXPECT_THAT(images, HasSubstr(" left/2.jpg\n\n"));
  const std::string points = test::ReadFileToString(dir.File("points3D.txt"));
  EXPECT_EQ(points.rfind("# 3D point list with one line of data per point:\n"
                         "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as "
                         "(IMAGE_ID, POINT2D_IDX)\n"
                         "# Number of points: " +
                             std::to_string(model.points3D.size()) +
                             ", mean track length: ",
                         0),
            0u);
}

TEST(SparseModel, BinaryFileSizesFollowTheFormat) {
  test::TempDir dir;
  const SparseModel model = RandomModel(7);
  WriteSparseModel(model, dir.path());
  uint64_t cameras = 8;
  for (const auto& [id, camera] : model.cameras) {
    cameras += 4 + 4 + 8 + 8 + 8 * camera.params.size();
  }
  uint64_t images = 8;
  for (const auto& [id, image] : model.images) {
    images +=
        4 + 7 * 8 + 4 + image.name.size() + 1 + 8 + 24 * image.points2D.size();
  }
  uint64_t points = 8;
  for (const auto& [id, point] : model.points3D) {
    points += 8 + 24 + 3 + 8 + 8 + 8 * point.track.size();
  }
  EXPECT_EQ(fs::file_size(dir.File("cameras.bin")), cameras);
  EXPECT_EQ(fs::file_size(dir.File("images.bin")), images);
  EXPECT_EQ(fs::file_size(dir.File("points3D.bin")), points);
}

TEST(SparseModel, BinaryBytesMatchHandWrittenLayout) {
  SparseModel model;
  Camera camera;
  camera.camera_id = 7;
  camera.model_id = CameraModelId::kPinhole;
  camera.width = 640;
  camera.height = 480;
  camera.params = {1.0, 0.5, 320.0, -2.0};
  model.cameras[7] = camera;
  Image image;
  image.image_id = 2;
  image.camera_id = 7;
  image.name = "a.png";
  image.cam_from_world.translation.z() = 0.5;
  Point2D point;
  point.xy = Eigen::Vector2d(0.5, 1.0);
  image.points2D.push_back(point);
  model.images[2] = image;

  test::TempDir dir;
  WriteSparseModel(model, dir.path());
  EXPECT_EQ(test::ReadFileToString(dir.File("cameras.bin")),
            Hex("01 00 00 00 00 00 00 00"      // 1 camera
                " 07 00 00 00"                 // camera_id 7
                " 01 00 00 00"                 // PINHOLE
                " 80 02 00 00 00 00 00 00"     // width 640
                " e0 01 00 00 00 00 00 00"     // height 480
                " 00 00 00 00 00 00 f0 3f"     // 1.0
                " 00 00 00 00 00 00 e0 3f"     // 0.5
                " 00 00 00 00 00 00 74 40"     // 320.0
                " 00 00 00 00 00 00 00 c0"));  // -2.0
  EXPECT_EQ(test::ReadFileToString(dir.File("images.bin")),
            Hex("01 00 00 00 00 00 00 00"      // 1 image
                " 02 00 00 00"                 // image_id 2
                " 00 00 00 00 00 00 f0 3f"     // qw 1
                " 00 00 00 00 00 00 00 00"     // qx
                " 00 00 00 00 00 00 00 00"     // qy
                " 00 00 00 00 00 00 00 00"     // qz
                " 00 00 00 00 00 00 00 00"     // tx
                " 00 00 00 00 00 00 00 00"     // ty
                " 00 00 00 00 00 00 e0 3f"     // tz 0.5
                " 07 00 00 00"                 // camera_id 7
                " 61 2e 70 6e 67 00"           // "a.png"
                " 01 00 00 00 00 00 00 00"     // 1 point2D
                " 00 00 00 00 00 00 e0 3f"     // x 0.5
                " 00 00 00 00 00 00 f0 3f"     // y 1.0
                " ff ff ff ff ff ff ff ff"));  // no point3D
  EXPECT_EQ(test::ReadFileToString(dir.File("points3D.bin")),
            Hex("00 00 00 00 00 00 00 00"));
}

// Lengths to cut a file of `size` bytes at: every length near the start and
// the end, a prime stride in between.
std::vector<size_t> CutLengths(size_t size) {
  std::vector<size_t> lengths;
  for (size_t length = 0; length < size; length += length < 80 ? 1 : 37) {
    lengths.push_back(length);
  }
  for (size_t length = size > 80 ? size - 80 : 0; length < size; ++length) {
    lengths.push_back(length);
  }
  return lengths;
}

TEST(SparseModel, TruncatedFilesThrowNamingTheFile) {
  test::TempDir dir;
  const SparseModel model = RandomModel(8);
  WriteSparseModel(model, dir.File("model"));
  for (const char* name : {"cameras.bin", "images.bin", "points3D.bin"}) {
    const std::string bytes =
        test::ReadFileToString(dir.File(std::string("model/") + name));
    const std::string cut = dir.File(std::string("cut_") + name);
    for (const size_t length : CutLengths(bytes.size())) {
      test::WriteStringToFile(cut, bytes.substr(0, length));
      const std::string error = ErrorOf([&] {
        if (name[0] == 'c') ReadCamerasBinary(cut);
        if (name[0] == 'i') ReadImagesBinary(cut);
        if (name[0] == 'p') ReadPoints3DBinary(cut);
      });
      ASSERT_THAT(error, HasSubstr(cut + ": truncated")) << length;
    }
  }
  // The message locates the failure: cut 3 bytes into qw of the last image.
  const std::string bytes =
      test::ReadFileToString(dir.File("model/images.bin"));
  const Image& last = model.images.rbegin()->second;
  const size_t last_offset = bytes.size() - (4 + 56 + 4 + last.name.size() + 1 +
                                             8 + 24 * last.points2D.size());
  const std::string cut = dir.File("cut.bin");
  test::WriteStringToFile(cut, bytes.substr(0, last_offset + 4 + 3));
  EXPECT_EQ(ErrorOf([&] { ReadImagesBinary(cut); }),
            cut +
                ": truncated in image 8 of 8 (image_id 22): needed 8 bytes "
                "at offset " +
                std::to_string(last_offset + 4) + ", file has " +
                std::to_string(last_offset + 7) + " bytes");
}

TEST(SparseModel, UnknownCameraModelIdThrowsNamingTheIds) {
  test::TempDir dir;
  const std::string file = dir.File("cameras.bin");
  test::WriteStringToFile(file, Hex("01 00 00 00 00 00 00 00"
                                    " 03 00 00 00"  // camera_id 3
                                    " 63 00 00 00"  // model 99
                                    " 80 02 00 00 00 00 00 00"
                                    " e0 01 00 00 00 00 00 00"));
  const std::string error = ErrorOf([&] { ReadCamerasBinary(file); });
  EXPECT_THAT(error, HasSubstr(file));
  EXPECT_THAT(error, HasSubstr("camera model id 99"));
  EXPECT_THAT(error, HasSubstr("camera_id 3"));
}

TEST(SparseModel, CorruptCountsThrowWithoutHugeAllocations) {
  test::TempDir dir;
  const std::string file = dir.File("corrupt.bin");
  const std::string huge = Hex("ff ff ff ff ff ff ff 7f 00 00 00 00");
  test::WriteStringToFile(file, huge);
  for (const auto& read : std::vector<std::function<void()>>{
           [&] { ReadCamerasBinary(file); }, [&] { ReadImagesBinary(file); },
           [&] { ReadPoints3DBinary(file); }}) {
    EXPECT_THAT(ErrorOf(read),
                HasSubstr(file + ": truncated or corrupt in header"));
  }

  // A huge points2D count inside the first image.
  SparseModel model = RandomModel(9);
  WriteSparseModel(model, dir.File("model"));
  std::string bytes = test::ReadFileToString(dir.File("model/images.bin"));
  const Image& first = model.images.begin()->second;
  const size_t count_offset = 8 + 4 + 56 + 4 + first.name.size() + 1;
  bytes.replace(count_offset, 8, Hex("00 00 00 00 00 00 00 10"));
  test::WriteStringToFile(file, bytes);
  EXPECT_THAT(ErrorOf([&] { ReadImagesBinary(file); }),
              HasSubstr("truncated or corrupt in image 1 of 8 (image_id 1): "
                        "1152921504606846976 points2D"));

  // Bytes after the last record.
  test::WriteStringToFile(
      file, test::ReadFileToString(dir.File("model/cameras.bin")) + "x");
  EXPECT_THAT(ErrorOf([&] { ReadCamerasBinary(file); }),
              HasSubstr("1 unexpected bytes after the last record"));
}

TEST(SparseModel, TextBadLineThrowsNamingTheLineNumber) {
  test::TempDir dir;
  const std::string file = dir.File("model.txt");
  const auto error_of = [&](const std::string& content, auto read) {
    test::WriteStringToFile(file, content);
    return ErrorOf([&] { read(file); });
  };
  const std::string header = "# comment\n# comment\n# comment\n";
  EXPECT_THAT(error_of(header + "1 PINHOLE 640 480 500 500 320 240\n\n"
                                "2 PINHOLE 640 480 500 500 320\n",
                       ReadCamerasText),
              AllOf(HasSubstr(file + ":6: "), HasSubstr("camera 2")));
  EXPECT_THAT(
      error_of(header + "1 PINHOL 640 480 500 500 320 240\n", ReadCamerasText),
      AllOf(HasSubstr(file + ":4: "), HasSubstr("PINHOL")));
  EXPECT_THAT(error_of(header + "1 SIMPLE_PINHOLE 640 4x0 500 320 240\n",
                       ReadCamerasText),
              HasSubstr(file + ":4: invalid HEIGHT '4x0'"));
  EXPECT_THAT(error_of(header + "\n1 1 0 0 0 0 0 0 1 a.png\n1 2 -1 3\n",
                       ReadImagesText),
              HasSubstr(file + ":6: missing Y"));
  EXPECT_THAT(error_of(header + "1 1 0 0 0 0 0 0 1\n\n", ReadImagesText),
              HasSubstr(file + ":4: missing NAME"));
  EXPECT_THAT(error_of(header + "1 1 2 3 10 20 30 0.5 1 0\n"
                                "2 1 2 3 10 256 30 0.5 1 1\n",
                       ReadPoints3DText),
              HasSubstr(file + ":5: invalid G '256'"));
  EXPECT_THAT(error_of(header + "1 1 2 3 10 20 30 0.5 1\n", ReadPoints3DText),
              HasSubstr(file + ":4: missing POINT2D_IDX"));
  EXPECT_THAT(ErrorOf([&] { ReadCamerasText(dir.File("missing.txt")); }),
              HasSubstr(dir.File("missing.txt") + ": cannot open"));
}

TEST(SparseModel, TextImagesKeepTheEmptyPointsLine) {
  test::TempDir dir;
  const std::string file = dir.File("images.txt");
  test::WriteStringToFile(file,
                          "# Image list\n"
                          "\n"
                          "1 1 0 0 0 1 2 3 5 first image.png\r\n"
                          "\r\n"
                          "# between images\n"
                          "2 0.5 0.5 0.5 0.5 0 0 0 5 b.png\n"
                          "10.5 20.25 -1 3 4 42\n"
                          "3 1 0 0 0 0 0 0 5 last.png\n");
  const std::map<uint32_t, Image> images = ReadImagesText(file);
  ASSERT_EQ(images.size(), 3u);
  EXPECT_EQ(images.at(1).name, "first image.png");
  EXPECT_TRUE(images.at(1).points2D.empty());
  EXPECT_EQ(images.at(1).cam_from_world.translation, Eigen::Vector3d(1, 2, 3));
  ASSERT_EQ(images.at(2).points2D.size(), 2u);
  EXPECT_EQ(images.at(2).points2D[0].xy, Eigen::Vector2d(10.5, 20.25));
  EXPECT_FALSE(images.at(2).points2D[0].HasPoint3D());
  EXPECT_EQ(images.at(2).points2D[1].point3D_id, 42u);
  EXPECT_TRUE(images.at(3).points2D.empty());
}

TEST(SparseModel, ReadSparseModelNeedsAModel) {
  test::TempDir dir;
  EXPECT_EQ(
      ErrorOf([&] { ReadSparseModel(dir.path()); }),
      dir.path() + ": no COLMAP model (cameras.bin or cameras.txt) found");
  // cameras.bin alone: the missing images.bin is named.
  WriteSparseModel(RandomModel(10), dir.path());
  fs::remove(dir.File("images.bin"));
  EXPECT_EQ(ErrorOf([&] { ReadSparseModel(dir.path()); }),
            dir.File("images.bin") + ": cannot open");
}

TEST(SparseModel, ReadSparseModelPrefersBinary) {
  test::TempDir dir;
  const SparseModel binary = RandomModel(11);
  WriteSparseModel(RandomModel(12), dir.path(), ModelFormat::kText);
  WriteSparseModel(binary, dir.path(), ModelFormat::kBinary);
  EXPECT_EQ(ListFolder(dir.path()).size(), 6u);  // text files left alone
  ExpectModelsEqual(binary, ReadSparseModel(dir.path()));
}

TEST(SparseModel, WritingTwiceReplacesFilesAndLeavesNoTempFolder) {
  test::TempDir dir;
  const std::string folder = dir.File("model");
  fs::create_directory(folder);
  test::WriteStringToFile(dir.File("model/notes.md"), "kept");
  WriteSparseModel(RandomRigModel(13), folder + "/");
  const SparseModel second = RandomModel(14);
  WriteSparseModel(second, folder);
  ExpectModelsEqual(second, ReadSparseModel(folder));
  // The old rigs.bin / frames.bin do not survive next to the new model.
  EXPECT_EQ(ListFolder(folder),
            (std::vector<std::string>{"cameras.bin", "images.bin", "notes.md",
                                      "points3D.bin"}));
  EXPECT_EQ(ListFolder(dir.path()), std::vector<std::string>{"model"});
}

TEST(SparseModel, WriteFailureThrowsNamingThePath) {
  test::TempDir dir;
  test::WriteStringToFile(dir.File("file"), "not a folder");
  const std::string path = dir.File("file/model");
  EXPECT_THAT(ErrorOf([&] { WriteSparseModel(RandomModel(15), path); }),
              HasSubstr(path + ": cannot write sparse model"));

  // An invalid model fails while writing; no temporary folder is left.
  SparseModel model = RandomModel(15);
  model.cameras.begin()->second.params.pop_back();
  EXPECT_THAT(
      ErrorOf([&] { WriteSparseModel(model, dir.File("model")); }),
      AllOf(HasSubstr(dir.File("model") + ": cannot write sparse model"),
            HasSubstr("camera 1")));
  EXPECT_EQ(ListFolder(dir.path()),
            (std::vector<std::string>{"file", "model"}));
  EXPECT_TRUE(fs::is_empty(dir.File("model")));
}

TEST(SparseModel, RigsAndFramesRoundTripWithExpectedSizes) {
  test::TempDir dir;
  const SparseModel model = RandomRigModel(16);
  WriteSparseModel(model, dir.File("bin"), ModelFormat::kBinary);
  // 8 + rig 1 (16 + sensor with pose 9 + 56 + sensor without pose 9) +
  // rig 2 (16).
  EXPECT_EQ(fs::file_size(dir.File("bin/rigs.bin")), 8u + 16 + 65 + 9 + 16);
  // 8 + frame 10 (68 + 2 * 16) + frame 11 (68 + 16).
  EXPECT_EQ(fs::file_size(dir.File("bin/frames.bin")), 8u + 100 + 84);
  ExpectModelsEqual(model, ReadSparseModel(dir.File("bin")));

  // Frame data: sensor type CAMERA (0), the image's camera, the image id.
  const std::string frames = test::ReadFileToString(dir.File("bin/frames.bin"));
  const std::string expected_data =
      Hex("00 00 00 00") + LittleEndian32(model.images.at(1).camera_id) +
      Hex("01 00 00 00 00 00 00 00");
  EXPECT_EQ(frames.substr(8 + 68, 16), expected_data);

  WriteSparseModel(model, dir.File("txt"), ModelFormat::kText);
  ExpectModelsEqual(model, ReadSparseModel(dir.File("txt")));
  const std::string rigs = test::ReadFileToString(dir.File("txt/rigs.txt"));
  EXPECT_THAT(rigs, HasSubstr("# Number of rigs: 2\n"));
  EXPECT_THAT(rigs, HasSubstr("\n4 1 CAMERA 7\n"));
  EXPECT_THAT(rigs, HasSubstr(" CAMERA 5 0\n"));
  EXPECT_THAT(test::ReadFileToString(dir.File("txt/frames.txt")),
              HasSubstr("\n11 4 1 0 0 0 0 0 0 1 CAMERA " +
                        std::to_string(model.images.at(7).camera_id) + " 7\n"));
}

// A stereo rig by hand, in COLMAP 3.12's layout (rigs.bin: rig_id u32,
// num_sensors u32, the reference sensor's type i32 and id u32, per other
// sensor type, id, has_pose u8 and sensor_from_rig qw qx qy qz tx ty tz;
// frames.bin: frame_id u32, rig_id u32, rig_from_world, num data u32, per
// datum sensor type i32, sensor id u32, data id u64), and its text twins.
TEST(SparseModel, RigAndFrameBytesMatchHandWrittenLayout) {
  SparseModel model;
  for (uint32_t id : {1u, 2u}) {
    Camera camera;
    camera.camera_id = id;
    camera.model_id = CameraModelId::kPinhole;
    camera.width = 640;
    camera.height = 480;
    camera.params = {500.0, 500.0, 320.0, 240.0};
    model.cameras[id] = camera;
    Image image;
    image.image_id = id;
    image.camera_id = id;
    image.name = id == 1 ? "left/0.png" : "right/0.png";
    image.cam_from_world.translation = Eigen::Vector3d(id == 1 ? 0.0 : -0.5, 0, 2);
    model.images[id] = image;
  }
  Rig rig;
  rig.rig_id = 1;
  rig.ref_camera_id = 1;
  RigSensor right;
  right.camera_id = 2;
  right.sensor_from_rig.translation.x() = -0.5;
  rig.sensors.push_back(right);
  model.rigs.push_back(rig);
  Frame frame;
  frame.frame_id = 1;
  frame.rig_id = 1;
  frame.rig_from_world.translation.z() = 2;
  frame.image_ids = {1, 2};
  model.frames.push_back(frame);

  test::TempDir dir;
  WriteSparseModel(model, dir.File("bin"));
  const std::string identity_rotation =
      Hex("00 00 00 00 00 00 f0 3f 00 00 00 00 00 00 00 00"
          " 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00");  // qw 1, qx qy qz 0
  const std::string zero = Hex("00 00 00 00 00 00 00 00");
  EXPECT_EQ(test::ReadFileToString(dir.File("bin/rigs.bin")),
            Hex("01 00 00 00 00 00 00 00"     // 1 rig
                " 01 00 00 00"                // rig_id 1
                " 02 00 00 00"                // 2 sensors
                " 00 00 00 00 01 00 00 00"    // reference: CAMERA 1
                " 00 00 00 00 02 00 00 00"    // CAMERA 2
                " 01") +                      // has a pose
                identity_rotation +
                Hex("00 00 00 00 00 00 e0 bf") + zero + zero);  // t = (-0.5, 0, 0)
  EXPECT_EQ(test::ReadFileToString(dir.File("bin/frames.bin")),
            Hex("01 00 00 00 00 00 00 00"     // 1 frame
                " 01 00 00 00"                // frame_id 1
                " 01 00 00 00") +             // rig_id 1
                identity_rotation + zero + zero +
                Hex("00 00 00 00 00 00 00 40"  // tz 2
                    " 02 00 00 00"             // 2 data
                    " 00 00 00 00 01 00 00 00 01 00 00 00 00 00 00 00"    // CAMERA 1, image 1
                    " 00 00 00 00 02 00 00 00 02 00 00 00 00 00 00 00"));  // CAMERA 2, image 2
  ExpectModelsEqual(model, ReadSparseModel(dir.File("bin")));

  WriteSparseModel(model, dir.File("txt"), ModelFormat::kText);
  EXPECT_EQ(test::ReadFileToString(dir.File("txt/rigs.txt")),
            "# Rig calib list with one line of data per calib:\n"
            "#   RIG_ID, NUM_SENSORS, REF_SENSOR_TYPE, REF_SENSOR_ID, SENSORS[] as (SENSOR_TYPE, "
            "SENSOR_ID, HAS_POSE, [QW, QX, QY, QZ, TX, TY, TZ])\n"
            "# Number of rigs: 1\n"
            "1 2 CAMERA 1 CAMERA 2 1 1 0 0 0 -0.5 0 0\n");
  EXPECT_EQ(test::ReadFileToString(dir.File("txt/frames.txt")),
            "# Frame list with one line of data per frame:\n"
            "#   FRAME_ID, RIG_ID, RIG_FROM_WORLD[QW, QX, QY, QZ, TX, TY, TZ], NUM_DATA_IDS, "
            "DATA_IDS[] as (SENSOR_TYPE, SENSOR_ID, DATA_ID)\n"
            "# Number of frames: 1\n"
            "1 1 1 0 0 0 0 0 2 2 CAMERA 1 1 CAMERA 2 2\n");
  ExpectModelsEqual(model, ReadSparseModel(dir.File("txt")));
}

TEST(SparseModel, CheckConsistencyNamesTheFirstProblem) {
  const SparseModel good = RandomModel(17);
  const auto error_of = [](const SparseModel& model) {
    return ErrorOf([&] { model.CheckConsistency(); });
  };

  SparseModel model = good;
  model.points3D.begin()->second.track.push_back({999, 0});
  EXPECT_THAT(error_of(model), HasSubstr("image 999"));
  EXPECT_THAT(error_of(model), HasSubstr("missing image"));

  model = good;
  model.images.begin()->second.camera_id = 42;
  EXPECT_THAT(error_of(model), HasSubstr("missing camera 42"));

  model = good;
  Point3D& point = model.points3D.begin()->second;
  const TrackElement element = point.track.front();
  point.track.erase(point.track.begin());
  EXPECT_THAT(error_of(model), HasSubstr("whose track does not contain it"));

  model = good;
  model.points3D.begin()->second.track.push_back(
      model.points3D.begin()->second.track.front());
  EXPECT_THAT(error_of(model), HasSubstr("duplicate track elements"));

  model = good;
  model.images.at(element.image_id).points2D[element.point2D_idx].point3D_id =
      kInvalidPoint3DId;
  EXPECT_THAT(error_of(model), HasSubstr("refers to no point3D"));
}

// Records of a COLMAP text file: the header lines, then the data records
// (`lines_per_record` lines each) sorted, since COLMAP 3.8 writes in hash
// order.
std::pair<std::string, std::vector<std::string>> TextRecords(
    const std::string& file, int lines_per_record) {
  std::istringstream in(test::ReadFileToString(file));
  std::string header;
  std::vector<std::string> records;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '#') {
      header += line + '\n';
      continue;
    }
    std::string record = line;
    for (int i = 1; i < lines_per_record && std::getline(in, line); ++i) {
      record += '\n' + line;
    }
    records.push_back(record);
  }
  std::sort(records.begin(), records.end());
  return {header, records};
}

TEST(SparseModel, Colmap38ReadsAndWritesTheSameFiles) {
  const std::string colmap = test::ColmapExecutable();
  if (colmap.empty()) GTEST_SKIP() << "colmap not found";
  // COLMAP 3.8 normalises quaternions when writing; use exactly normalised
  // ones so that its output can be compared bit for bit.
  const Eigen::Quaterniond kRotations[] = {
      Eigen::Quaterniond(1, 0, 0, 0), Eigen::Quaterniond(0.5, 0.5, 0.5, 0.5),
      Eigen::Quaterniond(0, 0, 1, 0), Eigen::Quaterniond(0.5, -0.5, 0.5, -0.5)};
  SparseModel model = RandomModel(18);
  for (auto& [image_id, image] : model.images) {
    image.cam_from_world.rotation = kRotations[image_id % 4];
  }
  test::TempDir dir;
  WriteSparseModel(model, dir.File("ours_bin"), ModelFormat::kBinary);
  WriteSparseModel(model, dir.File("ours_txt"), ModelFormat::kText);
  fs::create_directory(dir.File("colmap_txt"));
  fs::create_directory(dir.File("colmap_bin"));
  const auto convert = [&](const std::string& in, const std::string& out,
                           const char* type) {
    const test::CommandResult result = test::RunCommand(
        std::string(test::kColmapEnv) + "'" + colmap +
        "' model_converter --input_path '" + dir.File(in) +
        "' --output_path '" + dir.File(out) + "' --output_type " + type);
    ASSERT_EQ(result.exit_code, 0) << result.out << result.err;
  };
  convert("ours_bin", "colmap_txt", "TXT");
  convert("ours_txt", "colmap_bin", "BIN");

  for (const auto& [name, lines] : std::vector<std::pair<std::string, int>>{
           {"cameras.txt", 1}, {"images.txt", 2}, {"points3D.txt", 1}}) {
    EXPECT_EQ(TextRecords(dir.File("ours_txt/" + name), lines),
              TextRecords(dir.File("colmap_txt/" + name), lines))
        << name;
  }
  ExpectModelsEqual(model, ReadSparseModelBinary(dir.File("colmap_bin")));
  for (const char* name : {"cameras.bin", "images.bin", "points3D.bin"}) {
    EXPECT_EQ(fs::file_size(dir.File(std::string("ours_bin/") + name)),
              fs::file_size(dir.File(std::string("colmap_bin/") + name)))
        << name;
  }
}

}  // namespace
}  // namespace colmap_lidar
