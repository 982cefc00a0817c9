#include "colmap_ext/rig_config.h"

#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

const char* const kStereoRig = R"json([
  {
    "cameras": [
      {"image_prefix": "left/", "ref_sensor": true,
       "camera_model_name": "PINHOLE", "camera_params": [520, 521, 320, 240]},
      {"image_prefix": "right/",
       "cam_from_rig_rotation": [1, 0, 0, 0],
       "cam_from_rig_translation": [-0.4, 0, 0],
       "camera_model_name": "OPENCV",
       "camera_params": [520, 521, 320, 240, -0.01, 0.001, 0, 0]}
    ],
    "lidar": {"lidar_from_rig_rotation": [0.5, -0.5, 0.5, -0.5],
              "lidar_from_rig_translation": [0.1, -0.2, 0.05]}
  }
])json";

TEST(RigConfig, ParsesStereoRigWithLidar) {
  const RigConfig config = ParseRigConfig(kStereoRig, "rig.json");
  ASSERT_EQ(config.cameras.size(), 2u);
  EXPECT_EQ(config.RefCamera().image_prefix, "left/");
  const RigCameraConfig& right = config.cameras[1];
  EXPECT_FALSE(right.ref_sensor);
  EXPECT_EQ(right.cam_from_rig.translation, Eigen::Vector3d(-0.4, 0, 0));
  EXPECT_EQ(*right.camera_model_id, CameraModelId::kOpenCV);
  EXPECT_EQ(right.camera_params[4], -0.01);
  ASSERT_TRUE(config.lidar_from_rig.has_value());
  // w first: (0.5, -0.5, 0.5, -0.5) maps the rig's z (forward) to the
  // LiDAR's x (forward): x_lidar = R z_rig.
  const Eigen::Vector3d forward = config.lidar_from_rig->rotation * Eigen::Vector3d::UnitZ();
  EXPECT_LT((forward - Eigen::Vector3d::UnitX()).norm(), 1e-12);
  EXPECT_EQ(config.CameraIndexForImage("right/000003.png"), 1);
  EXPECT_EQ(config.CameraIndexForImage("other/000003.png"), -1);
}

TEST(RigConfig, WriteThenReadGivesTheSameConfig) {
  test::TempDir dir;
  const RigConfig config = ParseRigConfig(kStereoRig, "rig.json");
  WriteRigConfig(config, dir.File("rig.json"));
  const RigConfig back = ReadRigConfig(dir.File("rig.json"));
  ASSERT_EQ(back.cameras.size(), 2u);
  EXPECT_EQ(back.cameras[1].cam_from_rig.ToParams(), config.cameras[1].cam_from_rig.ToParams());
  EXPECT_EQ(back.cameras[1].camera_params, config.cameras[1].camera_params);
  EXPECT_EQ(back.lidar_from_rig->ToParams(), config.lidar_from_rig->ToParams());
}

void ExpectParseError(const std::string& json, const std::string& needle) {
  try {
    ParseRigConfig(json, "my_rig.json");
    ADD_FAILURE() << "accepted: " << json;
  } catch (const std::runtime_error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("my_rig.json"), std::string::npos) << message;
    EXPECT_NE(message.find(needle), std::string::npos) << message;
  }
}

TEST(RigConfig, BadConfigsNameFileAndField) {
  ExpectParseError("{not json", "not valid JSON");
  ExpectParseError("[]", "exactly one");
  ExpectParseError(R"([{"cameras": [{"ref_sensor": true}]}])", "image_prefix");
  ExpectParseError(R"([{"cameras": [{"image_prefix": "a/"}]}])", "ref_sensor");
  ExpectParseError(
      R"([{"cameras": [{"image_prefix": "a/", "ref_sensor": true, "camera_model_name": "NOPE"}]}])",
      "NOPE");
  ExpectParseError(
      R"([{"cameras": [{"image_prefix": "a/", "ref_sensor": true,
            "camera_model_name": "PINHOLE", "camera_params": [1, 2]}]}])",
      "camera_params");
  ExpectParseError(
      R"([{"cameras": [{"image_prefix": "a/", "ref_sensor": true},
                       {"image_prefix": "b/", "cam_from_rig_rotation": [0, 0, 0, 0]}]}])",
      "not a unit quaternion");
  ExpectParseError(
      R"([{"cameras": [{"image_prefix": "cam", "ref_sensor": true},
                       {"image_prefix": "cam2/"}]}])",
      "ambiguous");
  EXPECT_THROW(ReadRigConfig("/nonexistent/rig.json"), std::runtime_error);
}

// Physically impossible or incomplete rigs are refused, not taken as the
// identity (before, each of these was read without a word, and with the
// identity for an extrinsic every pair was rejected with no hint why).
// Issue 14, class 7: a number too large for a double was an uncaught
// nlohmann out_of_range that named no file (found by rig_config_fuzzer); a
// folder given as the rig was "not valid JSON".
TEST(RigConfig, NumberOverflowAndAFolderAreNamedAsSuch) {
  ExpectParseError("[88E888888888888888]", "number overflow");
  test::TempDir dir;
  try {
    ReadRigConfig(dir.path());
    ADD_FAILURE() << "a folder was read as a rig config";
  } catch (const std::runtime_error& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.rfind(dir.path(), 0), 0u) << message;
    EXPECT_NE(message.find("is a folder"), std::string::npos) << message;
  }
}

TEST(RigConfig, IncompleteOrImpossibleRigsAreRefused) {
  const std::string cameras =
      R"("cameras": [{"image_prefix": "left/", "ref_sensor": true},
                     {"image_prefix": "right/", "cam_from_rig_translation": [-0.4, 0, 0]}])";
  auto rig = [&](const std::string& rest) { return "[{" + cameras + rest + "}]"; };
  ExpectParseError(rig(R"(, "lidar": {})"), "'lidar_from_rig_rotation'");
  ExpectParseError(rig(R"(, "lidar": "yes")"), "got \"yes\"");
  ExpectParseError(rig(R"(, "lidar": {"lidar_from_rig_rotation": [1, 0, 0, 0]})"),
                   "'lidar_from_rig_translation'");
  ExpectParseError(
      rig(R"(, "lidar": {"lidar_from_rig_rotation": [1e-9, 0, 0, 0],
                         "lidar_from_rig_translation": [0, 0, 0]})"),
      "'lidar_from_rig_rotation' is not a unit quaternion (norm 0.000000)");
  ExpectParseError(
      rig(R"(, "lidar": {"lidar_from_rig_rotation": [2, 0, 0, 0],
                         "lidar_from_rig_translation": [0, 0, 0]})"),
      "not a unit quaternion (norm 2.000000)");
  // A rounded unit quaternion is fine.
  const RigConfig rounded = ParseRigConfig(
      rig(R"(, "lidar": {"lidar_from_rig_rotation": [0.7071, 0, 0.7071, 0],
                         "lidar_from_rig_translation": [0, 0, 0.1]})"),
      "my_rig.json");
  ASSERT_TRUE(rounded.lidar_from_rig.has_value());
  EXPECT_NEAR(rounded.lidar_from_rig->rotation.norm(), 1, 1e-12);
  // No baseline: the right camera on the left one.
  ExpectParseError(R"([{"cameras": [{"image_prefix": "left/", "ref_sensor": true},
                                    {"image_prefix": "right/"}]}])",
                   "cameras[1] ('right/') is 0.000000 m from the reference camera");
  ExpectParseError(R"([{"cameras": [{"image_prefix": "left/", "ref_sensor": true},
                                    {"image_prefix": "right/",
                                     "cam_from_rig_translation": [0.0001, 0, 0]}]}])",
                   "a stereo baseline of at least 1 mm is needed");
  // Focal lengths must be positive, each of them.
  for (const char* params : {"[0, 400, 320, 240]", "[400, -1, 320, 240]"}) {
    ExpectParseError(std::string(R"([{"cameras": [{"image_prefix": "a/", "ref_sensor": true,
                                     "camera_model_name": "PINHOLE", "camera_params": )") +
                         params + "}]}]",
                     "'camera_params' holds a focal length of");
  }
  ExpectParseError(R"([{"cameras": [{"image_prefix": "a/", "ref_sensor": true,
                                     "camera_model_name": "SIMPLE_RADIAL",
                                     "camera_params": [0, 320, 240, 0.01]}]}])",
                   "focal length of 0.000000 (it must be positive)");
}

}  // namespace
}  // namespace colmap_lidar

namespace colmap_lidar {
namespace {

std::string RigWithLidarField(const std::string& field) {
  return R"([{"cameras": [{"image_prefix": "left/", "ref_sensor": true}],
      "lidar": {"lidar_from_rig_rotation": [1, 0, 0, 0],
                "lidar_from_rig_translation": [0.1, 0, 0], )" + field + "}}]";
}

// The calibration's uncertainty: sigma or covariance, read, written back,
// and refused where it cannot be an uncertainty.
TEST(RigConfig, TheExtrinsicsUncertaintyIsReadWrittenAndChecked) {
  RigConfig config = ParseRigConfig(RigWithLidarField(R"("lidar_from_rig_sigma": [0.2, 0.01])"),
                                    "rig.json");
  ASSERT_TRUE(config.lidar_from_rig_sigma.has_value());
  EXPECT_EQ((*config.lidar_from_rig_sigma)[0], 0.2);
  EXPECT_EQ((*config.lidar_from_rig_sigma)[1], 0.01);
  test::TempDir dir;
  WriteRigConfig(config, dir.File("rig.json"));
  EXPECT_EQ(ReadRigConfig(dir.File("rig.json")).lidar_from_rig_sigma, config.lidar_from_rig_sigma);

  std::string diagonal = "[";
  for (int i = 0; i < 36; ++i) diagonal += std::string(i ? "," : "") + (i % 7 == 0 ? "1e-4" : "0");
  diagonal += "]";
  config = ParseRigConfig(RigWithLidarField(R"("lidar_from_rig_covariance": )" + diagonal),
                          "rig.json");
  ASSERT_TRUE(config.lidar_from_rig_covariance.has_value());
  EXPECT_EQ((*config.lidar_from_rig_covariance)[7], 1e-4);
  WriteRigConfig(config, dir.File("rig2.json"));
  EXPECT_EQ(ReadRigConfig(dir.File("rig2.json")).lidar_from_rig_covariance,
            config.lidar_from_rig_covariance);

  ExpectParseError(RigWithLidarField(R"("lidar_from_rig_sigma": [0, 0.01])"), "must be positive");
  ExpectParseError(RigWithLidarField(R"("lidar_from_rig_sigma": [1])"), "list of 2 numbers");
  ExpectParseError(RigWithLidarField(R"("lidar_from_rig_covariance": [1, 2])"), "list of 36");
  std::string negative = diagonal;
  negative.replace(1, 4, "-1e-4");
  ExpectParseError(RigWithLidarField(R"("lidar_from_rig_covariance": )" + negative),
                   "symmetric positive definite");
  ExpectParseError(RigWithLidarField(R"("lidar_from_rig_sigma": [1, 0.1], "lidar_from_rig_covariance": )" +
                                     diagonal),
                   "not both");
}

}  // namespace
}  // namespace colmap_lidar
