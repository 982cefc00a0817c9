#include "datasets/kitti_converter.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include <gtest/gtest.h>

#include "lidar/occupancy_grid.h"
#include "sfm/pair_validation.h"
#include "lidar/point_cloud.h"
#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;
using test::TempDir;

// Runs `body`, expecting a std::runtime_error whose message holds every
// string of `needles`.
void ExpectError(const std::function<void()>& body, const std::vector<std::string>& needles) {
  try {
    body();
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    const std::string message = e.what();
    for (const std::string& needle : needles) {
      EXPECT_NE(message.find(needle), std::string::npos) << message;
    }
  }
}

// ---------------------------------------------------------------------------
// A small hand-written KITTI folder (PNG headers only, tiny scans).

const Eigen::Vector3d kT2(0.06, -0.001, 0.004);
const Eigen::Vector3d kT3(-0.47, 0.002, 0.005);

Eigen::Matrix3d TestK() {
  Eigen::Matrix3d K;
  K << 700, 0, 600, 0, 710, 180, 0, 0, 1;
  return K;
}

// Velodyne (x forward, y left, z up) to camera (x right, y down, z forward),
// LiDAR 0.3 m behind and 0.1 m above camera 0.
Matrix3x4d TestTr() {
  Matrix3x4d Tr;
  Tr << 0, -1, 0, 0, 0, 0, -1, -0.1, 1, 0, 0, -0.3;
  return Tr;
}

Matrix3x4d Projection(const Eigen::Vector3d& t) {
  Matrix3x4d Rt;
  Rt << Eigen::Matrix3d::Identity(), t;
  return TestK() * Rt;
}

std::string MatrixLine(const std::string& key, const Matrix3x4d& m) {
  std::ostringstream line;
  line.precision(17);
  line << key << ":";
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) line << " " << m(r, c);
  }
  return line.str() + "\n";
}

std::string TestCalibrationText() {
  return MatrixLine("P0", Projection(Eigen::Vector3d::Zero())) +
         MatrixLine("P1", Projection(Eigen::Vector3d(-0.54, 0, 0))) +
         MatrixLine("P2", Projection(kT2)) + MatrixLine("P3", Projection(kT3)) +
         MatrixLine("Tr", TestTr());
}

// A PNG signature and IHDR chunk of a width x height RGB image (all that the
// converter reads).
void WritePngHeader(const std::string& path, uint32_t width, uint32_t height) {
  std::string bytes = "\x89PNG\r\n\x1a\n";
  bytes += std::string("\0\0\0\x0d", 4) + "IHDR";
  for (const uint32_t value : {width, height}) {
    for (int shift = 24; shift >= 0; shift -= 8) bytes += static_cast<char>(value >> shift);
  }
  bytes += std::string("\x08\x02\0\0\0", 5) + std::string(4, '\0');  // depth..., CRC
  test::WriteStringToFile(path, bytes);
}

// Frames 0..num_lidar-1 with stereo + scan, then num_extra stereo-only frames
// in extra_stereo_no_lidar/; frame k is 1 m ahead of frame k-1 (along z).
void WriteTestKitti(const std::string& dir, int num_lidar, int num_extra, int num_poses) {
  fs::create_directories(dir);
  test::WriteStringToFile(dir + "/calib.txt", TestCalibrationText());
  std::string poses;
  for (int k = 0; k < num_poses; ++k) {
    poses += "1 0 0 0 0 1 0 0 0 0 1 " + std::to_string(k) + "\n";
  }
  test::WriteStringToFile(dir + "/poses_gt_02.txt", poses);
  for (int k = 0; k < num_lidar + num_extra; ++k) {
    const std::string base = k < num_lidar ? dir : dir + "/extra_stereo_no_lidar";
    char name[16];
    std::snprintf(name, sizeof(name), "%06d", k);
    for (const char* side : {"/left/", "/right/"}) {
      fs::create_directories(base + side);
      WritePngHeader(base + side + name + ".png", 64, 48);
    }
    if (k < num_lidar) {
      fs::create_directories(dir + "/lidar");
      test::WriteStringToFile(dir + "/lidar/" + name + ".bin", std::string(32, '\0'));
    }
  }
}

KittiConvertOptions TestOptions(const TempDir& dir) {
  KittiConvertOptions options;
  options.kitti_path = dir.File("kitti");
  options.output_path = dir.File("out");
  return options;
}

TEST(KittiCalibration, ParsesHandWrittenFile) {
  TempDir dir;
  test::WriteStringToFile(dir.File("calib.txt"),
                          "Tr_imu_velo: 1 2 3\n\n" + TestCalibrationText());
  const KittiCalibration calibration = ReadKittiCalibration(dir.File("calib.txt"));
  EXPECT_LT((calibration.P[2] - Projection(kT2)).norm(), 1e-12);
  EXPECT_LT((calibration.CameraOffset(2) - kT2).norm(), 1e-12);
  EXPECT_LT((calibration.CameraOffset(3) - kT3).norm(), 1e-12);
  EXPECT_LT((calibration.CamFromCam0(3) * Eigen::Vector3d::Zero() - kT3).norm(), 1e-12);
  // COLMAP's principal point is half a pixel further than KITTI's.
  EXPECT_EQ(calibration.PinholeParams(2), (std::vector<double>{700, 710, 600.5, 180.5}));
  EXPECT_LT((calibration.Cam0FromVelo().ToMatrix() - TestTr()).norm(), 1e-12);
}

TEST(KittiCalibration, BadFilesNameFileAndKey) {
  TempDir dir;
  const std::string path = dir.File("calib.txt");
  const std::string good = TestCalibrationText();
  const size_t p2 = good.find("P2:"), p3 = good.find("P3:");

  ExpectError([&] { ReadKittiCalibration(dir.File("missing.txt")); }, {"missing.txt"});
  // A truncated P2 line (its last number cut off).
  const std::string truncated = good.substr(0, good.rfind(' ', p3 - 1)) + "\n" +
                                good.substr(p3);
  test::WriteStringToFile(path, truncated);
  ExpectError([&] { ReadKittiCalibration(path); },
              {path, "P2", "expected 12 numbers, found 11"});
  test::WriteStringToFile(path, good.substr(0, p2) + good.substr(p3));
  ExpectError([&] { ReadKittiCalibration(path); }, {path, "no P2 line"});
  test::WriteStringToFile(path, good.substr(0, good.find("Tr:")));
  ExpectError([&] { ReadKittiCalibration(path); }, {path, "no Tr line"});
  test::WriteStringToFile(path, good + "P2: 1 2 3\n");
  ExpectError([&] { ReadKittiCalibration(path); }, {path, "P2", "twice"});
  test::WriteStringToFile(path, "P0 1 0 0\n");
  ExpectError([&] { ReadKittiCalibration(path); }, {path, "line 1"});
  std::string not_number = good;
  not_number.replace(p2 + 4, 3, "abc");
  test::WriteStringToFile(path, not_number);
  ExpectError([&] { ReadKittiCalibration(path); }, {path, "P2", "not a finite number"});
  Matrix3x4d skewed = Projection(kT2);
  skewed(0, 1) = 1.0;
  test::WriteStringToFile(path, good.substr(0, p2) + MatrixLine("P2", skewed) + good.substr(p3));
  ExpectError([&] { ReadKittiCalibration(path); }, {path, "P2", "K [I | t]"});
}

TEST(KittiPoses, ParsesLinesAndRejectsBadOnes) {
  TempDir dir;
  const std::string path = dir.File("poses.txt");
  test::WriteStringToFile(path,
                          "1 0 0 0 0 1 0 0 0 0 1 0\n"
                          "0 -1 0 1.5 1 0 0 2 0 0 1 3\n");
  const std::vector<Rigid3d> poses = ReadKittiPoses(path);
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_EQ(poses[1].translation, Eigen::Vector3d(1.5, 2, 3));
  // Row-major: world_from_cam0 maps the camera's x axis to the world's y.
  EXPECT_LT((poses[1].rotation * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(),
            1e-12);
  test::WriteStringToFile(path, "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1\n");
  ExpectError([&] { ReadKittiPoses(path); }, {path, "line 2", "found 11"});
  ExpectError([&] { ReadKittiPoses(dir.File("none.txt")); }, {"none.txt"});
}

TEST(PngImageSize, ReadsIhdrAndRejectsOtherFiles) {
  TempDir dir;
  WritePngHeader(dir.File("a.png"), 1241, 376);
  EXPECT_EQ(ReadPngImageSize(dir.File("a.png")), Eigen::Vector2i(1241, 376));
  test::WriteStringToFile(dir.File("b.png"), "\xff\xd8\xff\xe0 a JPEG really, not a PNG");
  ExpectError([&] { ReadPngImageSize(dir.File("b.png")); }, {"b.png", "not a PNG"});
  test::WriteStringToFile(dir.File("c.png"), "\x89PNG");
  ExpectError([&] { ReadPngImageSize(dir.File("c.png")); }, {"c.png", "not a PNG"});
}

TEST(KittiConvertOptions, CheckRejectsBadOptions) {
  KittiConvertOptions options;
  options.kitti_path = "/data/kitti";
  options.output_path = "/tmp/out";
  std::string error;
  EXPECT_TRUE(options.Check(&error)) << error;
  options.max_stations = 0;
  EXPECT_FALSE(options.Check(&error));
  EXPECT_NE(error.find("max_stations"), std::string::npos);
  options.max_stations = 3;
  options.output_path = "/data/kitti/converted/";
  EXPECT_FALSE(options.Check(&error));
  EXPECT_NE(error.find("contain"), std::string::npos);
  options.output_path = "";
  EXPECT_FALSE(options.Check(&error));
  EXPECT_THROW(ConvertKittiSequence(options), std::invalid_argument);
}

TEST(KittiConverter, ConvertsHandWrittenSequence) {
  TempDir dir;
  WriteTestKitti(dir.File("kitti"), 2, 2, 5);
  const KittiConvertResult result = ConvertKittiSequence(TestOptions(dir));
  EXPECT_EQ(result.num_stations, 4);
  EXPECT_EQ(result.num_scans, 2);
  EXPECT_EQ(result.stations, (std::vector<std::string>{"000000", "000001", "000002", "000003"}));
  const std::string out = dir.File("out");
  for (const std::string& name : result.stations) {
    EXPECT_TRUE(fs::is_regular_file(out + "/images/left/" + name + ".png")) << name;
    EXPECT_TRUE(fs::is_regular_file(out + "/images/right/" + name + ".png")) << name;
    EXPECT_EQ(fs::is_regular_file(out + "/lidar/" + name + ".bin"), name < "000002") << name;
  }

  const SparseModel model = ReadSparseModelText(out + "/ground_truth");
  ASSERT_EQ(model.cameras.size(), 2u);
  const Camera& camera = model.cameras.at(1);
  EXPECT_EQ(camera.model_id, CameraModelId::kPinhole);
  EXPECT_EQ(camera.width, 64u);
  EXPECT_EQ(camera.height, 48u);
  EXPECT_EQ(camera.params, (std::vector<double>{700, 710, 600.5, 180.5}));
  ASSERT_EQ(model.images.size(), 8u);
  for (const auto& [image_id, image] : model.images) {
    // Frame k: cam0 at (0, 0, k) in the world, the camera at -t_i from it.
    const bool left = image.name.rfind("left/", 0) == 0;
    const int k = std::stoi(image.name.substr(image.name.find('/') + 1));
    EXPECT_EQ(image.camera_id, left ? 1u : 2u);
    const Eigen::Vector3d expected = (left ? kT2 : kT3) - Eigen::Vector3d(0, 0, k);
    EXPECT_LT((image.cam_from_world.translation - expected).norm(), 1e-12) << image.name;
    EXPECT_LT(image.cam_from_world.rotation.angularDistance(Eigen::Quaterniond::Identity()),
              1e-12);
  }

  const RigConfig rig = ReadRigConfig(out + "/rig.json");
  ASSERT_EQ(rig.cameras.size(), 2u);
  EXPECT_LT((rig.cameras[1].cam_from_rig.translation - (kT3 - kT2)).norm(), 1e-12);
  ASSERT_TRUE(rig.lidar_from_rig.has_value());
  // The LiDAR origin in the left camera: Tr's translation plus t_2.
  const Eigen::Vector3d lidar_in_rig = rig.lidar_from_rig->Inverse() * Eigen::Vector3d::Zero();
  EXPECT_LT((lidar_in_rig - (Eigen::Vector3d(0, -0.1, -0.3) + kT2)).norm(), 1e-12);
  EXPECT_EQ(ReadRigConfig(out + "/ground_truth/rig.json").lidar_from_rig->ToParams(),
            rig.lidar_from_rig->ToParams());
}

TEST(KittiConverter, LimitsStationsAndLeavesOutExtraStereo) {
  TempDir dir;
  WriteTestKitti(dir.File("kitti"), 2, 2, 5);
  KittiConvertOptions options = TestOptions(dir);
  options.max_stations = 3;
  EXPECT_EQ(ConvertKittiSequence(options).num_stations, 3);
  options.include_extra_stereo = false;
  options.max_stations = 20;
  options.overwrite = true;
  const KittiConvertResult result = ConvertKittiSequence(options);
  EXPECT_EQ(result.num_stations, 2);
  EXPECT_EQ(result.ground_truth.images.size(), 4u);
  // The overwrite removed the images of the earlier, larger dataset.
  EXPECT_FALSE(fs::exists(dir.File("out/images/left/000002.png")));
}

TEST(KittiConverter, RefusesExistingDatasetWithoutOverwrite) {
  TempDir dir;
  WriteTestKitti(dir.File("kitti"), 2, 0, 2);
  KittiConvertOptions options = TestOptions(dir);
  ConvertKittiSequence(options);
  ExpectError([&] { ConvertKittiSequence(options); }, {dir.File("out"), "overwrite"});
  options.overwrite = true;
  EXPECT_EQ(ConvertKittiSequence(options).num_stations, 2);
}

TEST(KittiConverter, BrokenInputsNameTheFile) {
  TempDir dir;
  const std::string kitti = dir.File("kitti");
  WriteTestKitti(kitti, 2, 2, 5);
  const KittiConvertOptions options = TestOptions(dir);
  auto convert = [&options] { ConvertKittiSequence(options); };

  // Pose file one line short of the last frame.
  WriteTestKitti(kitti, 2, 2, 3);
  ExpectError(convert, {"poses_gt_02.txt", "too short", "000003"});
  WriteTestKitti(kitti, 2, 2, 4);
  fs::remove(kitti + "/extra_stereo_no_lidar/right/000003.png");
  ExpectError(convert, {"right/000003.png", "missing image"});
  WriteTestKitti(kitti, 2, 2, 4);
  WritePngHeader(kitti + "/right/000001.png", 64, 47);
  ExpectError(convert, {"right/000001.png", "64x47"});
  test::WriteStringToFile(kitti + "/right/000001.png", "not an image");
  ExpectError(convert, {"right/000001.png", "not a PNG"});
  WriteTestKitti(kitti, 2, 2, 4);
  test::WriteStringToFile(kitti + "/lidar/000001.bin", std::string(20, '\0'));
  ExpectError(convert, {"lidar/000001.bin", "multiple of 16"});
  WriteTestKitti(kitti, 2, 2, 4);
  WritePngHeader(kitti + "/left/frame.png", 64, 48);
  ExpectError(convert, {"left/frame.png", "frame name"});
  fs::remove(kitti + "/left/frame.png");
  fs::remove(kitti + "/calib.txt");
  ExpectError(convert, {"calib.txt"});
  // Nothing was written by the failed conversions.
  EXPECT_FALSE(fs::exists(dir.File("out")));
}

// ---------------------------------------------------------------------------
// The real KITTI sample (../shared/data/kitti_odom_seq02), converted once.

const std::string kKittiPath = COLMAP_LIDAR_SHARED_DIR "/data/kitti_odom_seq02";

class KittiSample : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (!fs::is_directory(kKittiPath)) return;
    dir_ = new TempDir("kitti_converter");
    KittiConvertOptions options;
    options.kitti_path = kKittiPath;
    options.output_path = dir_->File("dataset");
    result_ = new KittiConvertResult(ConvertKittiSequence(options));
  }
  static void TearDownTestSuite() {
    delete result_;
    delete dir_;
    result_ = nullptr;
    dir_ = nullptr;
  }
  void SetUp() override {
    if (dir_ == nullptr) {
      GTEST_SKIP() << "KITTI sample not found at " << kKittiPath << "; skipping";
    }
  }
  static std::string Dataset() { return dir_->File("dataset"); }
  // The image of `name` in the ground-truth model.
  static const Image& FindImage(const SparseModel& model, const std::string& name) {
    for (const auto& [image_id, image] : model.images) {
      if (image.name == name) return image;
    }
    throw std::runtime_error("no image " + name);
  }
  static Eigen::Vector3d Centre(const Image& image) {
    return image.cam_from_world.Inverse() * Eigen::Vector3d::Zero();
  }

  static TempDir* dir_;
  static KittiConvertResult* result_;
};
TempDir* KittiSample::dir_ = nullptr;
KittiConvertResult* KittiSample::result_ = nullptr;

TEST_F(KittiSample, CalibrationGivesFocalLengthAndBaseline) {
  const KittiCalibration calibration = ReadKittiCalibration(kKittiPath + "/calib.txt");
  EXPECT_NEAR(calibration.P[kKittiLeftCamera](0, 0), 718.856, 1e-3);
  const double baseline = (calibration.CameraOffset(kKittiRightCamera) -
                           calibration.CameraOffset(kKittiLeftCamera)).norm();
  EXPECT_NEAR(baseline, 0.5333, 1e-3);
}

TEST_F(KittiSample, GroundTruthHasEveryStereoPair) {
  EXPECT_EQ(result_->num_stations, 20);
  EXPECT_EQ(result_->num_scans, 10);
  const SparseModel model = ReadSparseModelText(Dataset() + "/ground_truth");
  ASSERT_EQ(model.images.size(), 40u);
  EXPECT_EQ(model.cameras.at(1).width, 1241u);
  EXPECT_EQ(model.cameras.at(1).height, 376u);
  for (int k = 0; k < 20; ++k) {
    char name[16];
    std::snprintf(name, sizeof(name), "%06d.png", k);
    const Image& left = FindImage(model, std::string("left/") + name);
    const Image& right = FindImage(model, std::string("right/") + name);
    EXPECT_TRUE(fs::is_regular_file(Dataset() + "/images/" + left.name));
    EXPECT_TRUE(fs::is_regular_file(Dataset() + "/images/" + right.name));
    EXPECT_EQ(fs::is_regular_file(Dataset() + "/lidar/" + std::string(name, 6) + ".bin"),
              k < 10);
    EXPECT_NEAR((Centre(right) - Centre(left)).norm(), 0.5333, 1e-3) << name;
    // The right camera lies to the right (+x) of the left one.
    EXPECT_NEAR((left.cam_from_world * Centre(right)).x(), 0.5333, 2e-3) << name;
  }
}

TEST_F(KittiSample, RelativePoseFollowsThePoseFile) {
  const SparseModel model = ReadSparseModelText(Dataset() + "/ground_truth");
  const Rigid3d left1_from_left0 = FindImage(model, "left/000001.png").cam_from_world *
                                   FindImage(model, "left/000000.png").cam_from_world.Inverse();
  // The same motion from the pose file, moved from cam0 to cam2.
  const std::vector<Rigid3d> world_from_cam0 = ReadKittiPoses(kKittiPath + "/poses_gt_02.txt");
  const Rigid3d left_from_cam0 =
      ReadKittiCalibration(kKittiPath + "/calib.txt").CamFromCam0(kKittiLeftCamera);
  const Rigid3d expected = left_from_cam0 * world_from_cam0[1].Inverse() * world_from_cam0[0] *
                           left_from_cam0.Inverse();
  EXPECT_LT((left1_from_left0.translation - expected.translation).norm(), 1e-9);
  EXPECT_LT(RotationDistanceDeg(left1_from_left0.rotation, expected.rotation), 1e-6);
  // The car drives about 1.5 m forward (+z of the camera) per frame.
  const Eigen::Vector3d centre1_in_left0 = left1_from_left0.Inverse() * Eigen::Vector3d::Zero();
  EXPECT_NEAR(centre1_in_left0.norm(), 1.5, 0.1);
  EXPECT_GT(centre1_in_left0.z(), 1.4);
}

TEST_F(KittiSample, LidarProjectsIntoTheLeftImage) {
  const RigConfig rig = ReadRigConfig(Dataset() + "/rig.json");
  ASSERT_TRUE(rig.lidar_from_rig.has_value());
  Camera camera = ReadSparseModelText(Dataset() + "/ground_truth").cameras.at(1);
  EXPECT_EQ(camera.params, rig.RefCamera().camera_params);
  const Rigid3d rig_from_lidar = rig.lidar_from_rig->Inverse();
  // KITTI's own chain for the same points: uv ~ P2 [Tr; 0 0 0 1] X, in
  // KITTI pixels (half a pixel less than COLMAP's).
  const KittiCalibration calibration = ReadKittiCalibration(kKittiPath + "/calib.txt");
  Eigen::Matrix4d velo_to_cam0 = Eigen::Matrix4d::Identity();
  velo_to_cam0.topRows<3>() = calibration.Tr;
  const Matrix3x4d kitti_projection = calibration.P[kKittiLeftCamera] * velo_to_cam0;

  const PointCloud scan = ReadKittiScan(Dataset() + "/lidar/000000.bin");
  std::vector<double> depths;
  double max_kitti_difference = 0;
  for (const Eigen::Vector3d& point : scan.points) {
    const Eigen::Vector3d in_rig = rig_from_lidar * point;
    if (in_rig.z() <= 0) continue;
    const Eigen::Vector2d uv = camera.ImgFromCam(in_rig.hnormalized());
    if (uv.x() < 0 || uv.y() < 0 || uv.x() >= camera.width || uv.y() >= camera.height) continue;
    depths.push_back(in_rig.z());
    const Eigen::Vector2d kitti_uv = (kitti_projection * point.homogeneous()).hnormalized();
    max_kitti_difference =
        std::max(max_kitti_difference, (uv - Eigen::Vector2d(0.5, 0.5) - kitti_uv).norm());
  }
  EXPECT_GE(depths.size(), 10000u);
  std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
  const double median_depth = depths[depths.size() / 2];
  EXPECT_GT(median_depth, 5.0);
  EXPECT_LT(median_depth, 40.0);
  // Only the projection of Tr's rotation onto SO(3) separates the two.
  EXPECT_LT(max_kitti_difference, 0.05);
}

TEST_F(KittiSample, RigConfigReadsBack) {
  for (const std::string file : {"/rig.json", "/ground_truth/rig.json"}) {
    const RigConfig rig = ReadRigConfig(Dataset() + file);
    ASSERT_EQ(rig.cameras.size(), 2u) << file;
    EXPECT_EQ(rig.RefCamera().image_prefix, "left/");
    EXPECT_EQ(rig.cameras[1].image_prefix, "right/");
    EXPECT_EQ(rig.cameras[1].camera_model_id, CameraModelId::kPinhole);
    EXPECT_NEAR(rig.cameras[1].cam_from_rig.translation.norm(), 0.5333, 1e-3);
    ASSERT_TRUE(rig.lidar_from_rig.has_value()) << file;
    EXPECT_EQ(rig.lidar_from_rig->ToParams(), result_->rig.lidar_from_rig->ToParams());
  }
  // rig.json and the ground truth agree: right = cam_from_rig * left.
  const RigConfig rig = ReadRigConfig(Dataset() + "/rig.json");
  EXPECT_NEAR(rig.cameras[1].cam_from_rig.translation.x(), -0.5333, 2e-3);
  const SparseModel model = ReadSparseModelText(Dataset() + "/ground_truth");
  for (const std::string& station : result_->stations) {
    const Rigid3d right_from_world =
        rig.cameras[1].cam_from_rig *
        FindImage(model, "left/" + station + ".png").cam_from_world;
    const Image& right = FindImage(model, "right/" + station + ".png");
    EXPECT_LT((right_from_world.translation - right.cam_from_world.translation).norm(), 1e-9)
        << station;
    EXPECT_LT(RotationDistanceDeg(right_from_world.rotation, right.cam_from_world.rotation),
              1e-6);
  }
}

TEST_F(KittiSample, BadInputsNameTheFile) {
  TempDir dir;
  KittiConvertOptions options;
  options.kitti_path = dir.File("no_such_kitti");
  options.output_path = dir.File("out");
  ExpectError([&] { ConvertKittiSequence(options); }, {"no_such_kitti", "not found"});

  // The real calib.txt with its P2 line cut short.
  std::string calib = test::ReadFileToString(kKittiPath + "/calib.txt");
  const size_t p2_end = calib.find('\n', calib.find("P2:"));
  calib.erase(calib.rfind(' ', p2_end), p2_end - calib.rfind(' ', p2_end));
  fs::create_directories(dir.File("kitti"));
  test::WriteStringToFile(dir.File("kitti/calib.txt"), calib);
  options.kitti_path = dir.File("kitti");
  ExpectError([&] { ConvertKittiSequence(options); },
              {dir.File("kitti/calib.txt"), "P2", "found 11"});
}

// Issue 11, case 1: on KITTI's single-sweep scans the paper's grid check
// (free space one cell short of each return) fails correct motions, because
// the rough road between two rings lies in cells the other scan's beams
// passed just above; the default grid (free space ending resolution /
// tan(grazing angle) short of a return) keeps them. The true motions (KITTI's
// GPS/INS) of scanned stations up to three frames (about 4.5 m) apart.
TEST_F(KittiSample, DefaultGridCheckKeepsTheTrueMotionsThePapersRuleFails) {
  const RigConfig rig = ReadRigConfig(Dataset() + "/rig.json");
  ASSERT_TRUE(rig.lidar_from_rig.has_value());
  const SparseModel truth = ReadSparseModelText(Dataset() + "/ground_truth");
  ScanGridOptions defaults, paper;
  paper.grazing_margin = false;
  ASSERT_TRUE(defaults.grazing_margin);
  std::vector<std::unique_ptr<ScanOccupancyGrid>> grids, paper_grids;
  for (int k = 0; k < 10; ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "/lidar/%06d.bin", k);
    const PointCloud scan = ReadKittiScan(Dataset() + name);
    grids.push_back(std::make_unique<ScanOccupancyGrid>(scan.points, defaults));
    paper_grids.push_back(std::make_unique<ScanOccupancyGrid>(scan.points, paper));
  }
  auto left = [&](int k) {
    char name[32];
    std::snprintf(name, sizeof(name), "left/%06d.png", k);
    return FindImage(truth, name).cam_from_world;
  };
  int kept = 0, kept_by_paper = 0, pairs = 0;
  for (int i = 0; i < 10; ++i) {
    for (int j = i + 1; j < 10 && j <= i + 3; ++j) {
      const Rigid3d motion = left(j) * left(i).Inverse();
      PairValidation now, before;
      CheckGridConsistency(*grids[i], *grids[j], motion, *rig.lidar_from_rig, 0.6, &now);
      CheckGridConsistency(*paper_grids[i], *paper_grids[j], motion, *rig.lidar_from_rig, 0.6,
                           &before);
      if (j <= i + 2) {
        EXPECT_TRUE(now.grid_valid) << i << "-" << j << ": r_c " << now.rc_ij.ratio << " / "
                                    << now.rc_ji.ratio;
      }
      ++pairs;
      kept += now.grid_valid ? 1 : 0;
      kept_by_paper += before.grid_valid ? 1 : 0;
    }
  }
  // Measured: 23 of 24 (1-4 scores 0.52 one way), the paper's rule 8 of 24
  // (neighbours 0.59-0.64 one way, pairs two or three apart 0.45-0.58).
  EXPECT_GE(kept, pairs - 1);
  EXPECT_LE(kept_by_paper, pairs / 2) << "the paper's rule fails most of KITTI's true motions";
}

}  // namespace
}  // namespace colmap_lidar
