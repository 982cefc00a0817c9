#include "colmap_ext/camera_models.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace colmap_lidar {
namespace {

// Calls `fn`, expects std::invalid_argument and returns its message ("" and
// a test failure if nothing or something else is thrown).
template <typename Fn>
std::string InvalidArgumentMessage(Fn&& fn) {
  try {
    fn();
  } catch (const std::invalid_argument& e) {
    return e.what();
  } catch (...) {
    ADD_FAILURE() << "threw something other than std::invalid_argument";
    return "";
  }
  ADD_FAILURE() << "did not throw";
  return "";
}

Camera MakeCamera(CameraModelId model_id, std::vector<double> params,
                  uint64_t width = 640, uint64_t height = 480) {
  Camera camera;
  camera.camera_id = 1;
  camera.model_id = model_id;
  camera.width = width;
  camera.height = height;
  camera.params = std::move(params);
  return camera;
}

// Expects CamFromImg to map `pixel` to `cam_point` and ImgFromCam back.
void ExpectMapsTo(const Camera& camera, const Eigen::Vector2d& cam_point,
                  const Eigen::Vector2d& pixel) {
  const Eigen::Vector2d projected = camera.ImgFromCam(cam_point);
  EXPECT_NEAR(projected.x(), pixel.x(), 1e-9);
  EXPECT_NEAR(projected.y(), pixel.y(), 1e-9);
  const Eigen::Vector2d lifted = camera.CamFromImg(pixel);
  EXPECT_NEAR(lifted.x(), cam_point.x(), 1e-12);
  EXPECT_NEAR(lifted.y(), cam_point.y(), 1e-12);
}

// Round trips over a grid covering the whole image, borders included:
// pixel -> camera -> pixel, and camera -> pixel -> camera for camera points
// on the pinhole grid ((u - cx) / fx, (v - cy) / fy) widened by 10%, which
// covers the image for the distortions used here.
void ExpectRoundTripOverImage(const Camera& camera) {
  constexpr int kSteps = 32;
  const double w = static_cast<double>(camera.width);
  const double h = static_cast<double>(camera.height);
  const Eigen::Vector2d centre(w / 2, h / 2);
  const double focal = camera.MeanFocalLength();
  double max_pixel_error = 0;
  double max_cam_error = 0;
  for (int i = 0; i <= kSteps; ++i) {
    for (int j = 0; j <= kSteps; ++j) {
      const Eigen::Vector2d pixel(w * i / kSteps, h * j / kSteps);
      const Eigen::Vector2d cam = camera.CamFromImg(pixel);
      ASSERT_TRUE(cam.allFinite()) << pixel.transpose();
      max_pixel_error =
          std::max(max_pixel_error, (camera.ImgFromCam(cam) - pixel).norm());

      const Eigen::Vector2d cam_point = 1.1 * (pixel - centre) / focal;
      const Eigen::Vector2d back =
          camera.CamFromImg(camera.ImgFromCam(cam_point));
      ASSERT_TRUE(back.allFinite()) << cam_point.transpose();
      max_cam_error = std::max(max_cam_error, (back - cam_point).norm());
    }
  }
  EXPECT_LT(max_pixel_error, 1e-9) << camera.ModelName();
  EXPECT_LT(max_cam_error, 1e-9) << camera.ModelName();
}

TEST(CameraModels, NamesIdsAndParamCountsMatchColmap) {
  struct Expected {
    int id;
    const char* name;
    int num_params;
    bool has_mapping;
  };
  // COLMAP's src/colmap/sensor/models.h (unchanged since 3.8).
  const Expected expected[] = {
      {0, "SIMPLE_PINHOLE", 3, true},
      {1, "PINHOLE", 4, true},
      {2, "SIMPLE_RADIAL", 4, true},
      {3, "RADIAL", 5, true},
      {4, "OPENCV", 8, true},
      {5, "OPENCV_FISHEYE", 8, true},
      {6, "FULL_OPENCV", 12, true},
      {7, "FOV", 5, false},
      {8, "SIMPLE_RADIAL_FISHEYE", 4, false},
      {9, "RADIAL_FISHEYE", 5, false},
      {10, "THIN_PRISM_FISHEYE", 12, false},
  };
  for (const Expected& e : expected) {
    const CameraModelId id = CameraModelIdFromInt(e.id);
    EXPECT_EQ(static_cast<int>(id), e.id);
    EXPECT_EQ(CameraModelIdToName(id), e.name);
    EXPECT_EQ(CameraModelNameToId(e.name), id);
    EXPECT_EQ(CameraModelNumParams(id), e.num_params) << e.name;
    EXPECT_EQ(CameraModelHasMapping(id), e.has_mapping) << e.name;
  }
  EXPECT_EQ(MakeCamera(CameraModelId::kOpenCV, {}).ModelName(), "OPENCV");
}

TEST(CameraModels, UnknownIdThrowsNamingTheId) {
  const std::string message =
      InvalidArgumentMessage([] { CameraModelIdFromInt(42); });
  EXPECT_NE(message.find("unknown camera model id 42"), std::string::npos)
      << message;
  EXPECT_NE(message.find("0-10"), std::string::npos) << message;
  EXPECT_NE(
      InvalidArgumentMessage([] { CameraModelIdFromInt(-1); }).find("id -1"),
      std::string::npos);
  EXPECT_NE(InvalidArgumentMessage([] {
              CameraModelIdToName(static_cast<CameraModelId>(11));
            }).find("id 11"),
            std::string::npos);
  EXPECT_NE(InvalidArgumentMessage([] {
              CameraModelNumParams(static_cast<CameraModelId>(42));
            }).find("id 42"),
            std::string::npos);
}

TEST(CameraModels, UnknownNameThrowsNamingTheName) {
  const std::string message =
      InvalidArgumentMessage([] { CameraModelNameToId("FISHEYE_9000"); });
  EXPECT_NE(message.find("FISHEYE_9000"), std::string::npos) << message;
  // Names are matched exactly, as COLMAP does.
  EXPECT_NE(InvalidArgumentMessage([] {
              CameraModelNameToId("pinhole");
            }).find("pinhole"),
            std::string::npos);
  EXPECT_THROW(CameraModelNameToId(""), std::invalid_argument);
}

TEST(CameraModels, WrongParamCountThrows) {
  const Camera camera =
      MakeCamera(CameraModelId::kOpenCV, {500, 500, 320, 240, 0.1});
  const std::string message =
      InvalidArgumentMessage([&] { camera.CheckParams(); });
  EXPECT_NE(message.find("OPENCV"), std::string::npos) << message;
  EXPECT_NE(message.find("expects 8"), std::string::npos) << message;
  EXPECT_NE(message.find("got 5"), std::string::npos) << message;
  EXPECT_THROW(camera.ImgFromCam(Eigen::Vector2d(0, 0)), std::invalid_argument);
  EXPECT_THROW(camera.CamFromImg(Eigen::Vector2d(0, 0)), std::invalid_argument);
  EXPECT_THROW(camera.MeanFocalLength(), std::invalid_argument);
  EXPECT_NO_THROW(
      MakeCamera(CameraModelId::kSimplePinhole, {500, 320, 240}).CheckParams());
}

TEST(CameraModels, UnsupportedModelMappingThrows) {
  for (const CameraModelId id :
       {CameraModelId::kFOV, CameraModelId::kSimpleRadialFisheye,
        CameraModelId::kRadialFisheye, CameraModelId::kThinPrismFisheye}) {
    const Camera camera = Camera::FromFocalLength(id, 500, 640, 480);
    const std::string expected = "camera model " + camera.ModelName() +
                                 " (id " +
                                 std::to_string(static_cast<int>(id)) +
                                 "): image/camera mapping not implemented";
    EXPECT_EQ(InvalidArgumentMessage(
                  [&] { camera.ImgFromCam(Eigen::Vector2d(0.1, 0.2)); }),
              expected);
    EXPECT_EQ(InvalidArgumentMessage(
                  [&] { camera.CamFromImg(Eigen::Vector2d(100, 200)); }),
              expected);
  }
}

TEST(CameraModels, MeanFocalLength) {
  EXPECT_EQ(MakeCamera(CameraModelId::kSimpleRadial, {500, 320, 240, 0.1})
                .MeanFocalLength(),
            500);
  EXPECT_EQ(MakeCamera(CameraModelId::kRadialFisheye, {300, 320, 240, 0, 0})
                .MeanFocalLength(),
            300);
  EXPECT_EQ(MakeCamera(CameraModelId::kPinhole, {500, 450, 320, 240})
                .MeanFocalLength(),
            475);
  EXPECT_EQ(MakeCamera(CameraModelId::kFOV, {400, 410, 320, 240, 0.5})
                .MeanFocalLength(),
            405);
}

TEST(CameraModels, FromFocalLengthMatchesColmapDefaults) {
  const Camera simple =
      Camera::FromFocalLength(CameraModelId::kSimpleRadial, 600, 641, 480);
  EXPECT_EQ(simple.model_id, CameraModelId::kSimpleRadial);
  EXPECT_EQ(simple.width, 641u);
  EXPECT_EQ(simple.height, 480u);
  EXPECT_EQ(simple.params, (std::vector<double>{600, 320.5, 240, 0}));

  EXPECT_EQ(
      Camera::FromFocalLength(CameraModelId::kOpenCV, 600, 640, 480).params,
      (std::vector<double>{600, 600, 320, 240, 0, 0, 0, 0}));
  // COLMAP initialises FOV's omega to 0.01, not 0.
  EXPECT_EQ(Camera::FromFocalLength(CameraModelId::kFOV, 600, 640, 480).params,
            (std::vector<double>{600, 600, 320, 240, 0.01}));
  for (int id = 0; id <= 10; ++id) {
    const Camera camera =
        Camera::FromFocalLength(CameraModelIdFromInt(id), 600, 640, 480);
    EXPECT_NO_THROW(camera.CheckParams()) << camera.ModelName();
    EXPECT_EQ(camera.MeanFocalLength(), 600) << camera.ModelName();
  }
}

TEST(CameraModels, SimplePinholeKnownValues) {
  // u = 500 * 0.1 + 320 = 370, v = 500 * -0.2 + 240 = 140.
  ExpectMapsTo(MakeCamera(CameraModelId::kSimplePinhole, {500, 320, 240}),
               Eigen::Vector2d(0.1, -0.2), Eigen::Vector2d(370, 140));
}

TEST(CameraModels, PinholeKnownValues) {
  // u = 500 * 0.1 + 320 = 370, v = 450 * -0.2 + 240 = 150.
  ExpectMapsTo(MakeCamera(CameraModelId::kPinhole, {500, 450, 320, 240}),
               Eigen::Vector2d(0.1, -0.2), Eigen::Vector2d(370, 150));
}

TEST(CameraModels, SimpleRadialKnownValues) {
  // (x, y) = (0.2, 0.1): r^2 = 0.05, 1 + k r^2 = 1.005,
  // (xd, yd) = (0.201, 0.1005), pixel = 500 (xd, yd) + (320, 240).
  ExpectMapsTo(MakeCamera(CameraModelId::kSimpleRadial, {500, 320, 240, 0.1}),
               Eigen::Vector2d(0.2, 0.1), Eigen::Vector2d(420.5, 290.25));
}

TEST(CameraModels, RadialKnownValues) {
  // r^2 = 0.05: 1 + k1 r^2 + k2 r^4 = 1 + 0.005 - 0.000125 = 1.004875,
  // (xd, yd) = (0.200975, 0.1004875).
  ExpectMapsTo(MakeCamera(CameraModelId::kRadial, {500, 320, 240, 0.1, -0.05}),
               Eigen::Vector2d(0.2, 0.1), Eigen::Vector2d(420.4875, 290.24375));
}

TEST(CameraModels, OpenCVKnownValues) {
  // k1 = -0.1, k2 = 0.01, p1 = 1e-3, p2 = -5e-4 at (x, y) = (0.2, 0.1):
  // r^2 = 0.05, radial = 1 - 0.005 + 0.000025 = 0.995025,
  // xd = 0.2 * radial + 2 p1 x y + p2 (r^2 + 2 x^2)
  //    = 0.199005 + 0.00004 - 0.000065 = 0.19898,
  // yd = 0.1 * radial + 2 p2 x y + p1 (r^2 + 2 y^2)
  //    = 0.0995025 - 0.00002 + 0.00007 = 0.0995525,
  // pixel = (500 xd + 320, 450 yd + 240).
  ExpectMapsTo(MakeCamera(CameraModelId::kOpenCV,
                          {500, 450, 320, 240, -0.1, 0.01, 1e-3, -5e-4}),
               Eigen::Vector2d(0.2, 0.1), Eigen::Vector2d(419.49, 284.798625));
}

TEST(CameraModels, OpenCVFisheyeKnownValues) {
  // (x, y) = (0.3, 0.4): r = 0.5, theta = atan(0.5) = 0.4636476090008061,
  // theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
  //         = 0.4738335646185729 for k = (0.1, 0.01, 0.001, 0.0001),
  // pixel = (400 x theta_d / r + 320, 380 y theta_d / r + 240).
  const Camera camera =
      MakeCamera(CameraModelId::kOpenCVFisheye,
                 {400, 380, 320, 240, 0.1, 0.01, 0.001, 0.0001});
  ExpectMapsTo(camera, Eigen::Vector2d(0.3, 0.4),
               Eigen::Vector2d(433.7200555084575, 384.04540364404613));
  // The optical axis maps to the principal point and back.
  ExpectMapsTo(camera, Eigen::Vector2d(0, 0), Eigen::Vector2d(320, 240));
}

TEST(CameraModels, FullOpenCVKnownValues) {
  // k1 = 0.1, k2 = 0.01, p1 = 1e-3, p2 = -5e-4, k3 = 0.001, k4 = 0.05,
  // k5 = 0.005, k6 = 0.0005 at (x, y) = (0.2, 0.1), r^2 = 0.05:
  // radial = (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)
  //        = 1.005025125 / 1.0025125625 = 1.002506265351662,
  // xd = x radial + 2 p1 x y + p2 (r^2 + 2 x^2) = 0.20047625307033243,
  // yd = y radial + 2 p2 x y + p1 (r^2 + 2 y^2) = 0.1003006265351662.
  ExpectMapsTo(MakeCamera(CameraModelId::kFullOpenCV,
                          {500, 450, 320, 240, 0.1, 0.01, 1e-3, -5e-4, 0.001,
                           0.05, 0.005, 0.0005}),
               Eigen::Vector2d(0.2, 0.1),
               Eigen::Vector2d(420.2381265351662, 285.13528194082477));
}

TEST(CameraModels, ZeroDistortionLiftsInClosedForm) {
  for (const CameraModelId id :
       {CameraModelId::kSimplePinhole, CameraModelId::kPinhole,
        CameraModelId::kSimpleRadial, CameraModelId::kRadial,
        CameraModelId::kOpenCV, CameraModelId::kFullOpenCV}) {
    const Camera camera = Camera::FromFocalLength(id, 500, 640, 480);
    const Eigen::Vector2d cam = camera.CamFromImg(Eigen::Vector2d(17.25, 401));
    EXPECT_EQ(cam.x(), (17.25 - 320) / 500) << camera.ModelName();
    EXPECT_EQ(cam.y(), (401.0 - 240) / 500) << camera.ModelName();
  }
}

TEST(CameraModels, PinholeRoundTripOverImage) {
  ExpectRoundTripOverImage(
      MakeCamera(CameraModelId::kSimplePinhole, {500, 320, 240}));
  ExpectRoundTripOverImage(
      MakeCamera(CameraModelId::kPinhole, {500, 520, 321, 239}));
}

TEST(CameraModels, SimpleRadialRoundTripOverImage) {
  ExpectRoundTripOverImage(
      MakeCamera(CameraModelId::kSimpleRadial, {500, 322, 238, -0.08}));
}

TEST(CameraModels, RadialRoundTripOverImage) {
  ExpectRoundTripOverImage(
      MakeCamera(CameraModelId::kRadial, {500, 322, 238, -0.1, 0.01}));
}

TEST(CameraModels, OpenCVRoundTripOverImage) {
  ExpectRoundTripOverImage(MakeCamera(
      CameraModelId::kOpenCV, {500, 500, 320, 240, -0.1, 0.01, 1e-3, -5e-4}));
}

TEST(CameraModels, OpenCVFisheyeRoundTripOverImage) {
  // f = 300 puts the image corners 53 degrees from the optical axis.
  ExpectRoundTripOverImage(
      MakeCamera(CameraModelId::kOpenCVFisheye,
                 {300, 305, 320, 240, 0.05, -0.01, 0.002, -0.0005}));
}

TEST(CameraModels, FullOpenCVRoundTripOverImage) {
  ExpectRoundTripOverImage(MakeCamera(
      CameraModelId::kFullOpenCV,
      {500, 500, 320, 240, -0.2, 0.05, 1e-3, -5e-4, -0.01, 0.05, 0.01, 0.001}));
}

TEST(CameraModels, FisheyeBeyondNinetyDegreesGivesNaN) {
  // Without distortion the image radius is f theta: radius 2 f means
  // theta = 2 rad > 90 degrees, a direction with no normalised coordinates.
  const Camera camera =
      Camera::FromFocalLength(CameraModelId::kOpenCVFisheye, 100, 640, 480);
  EXPECT_FALSE(camera.CamFromImg(Eigen::Vector2d(320 + 200, 240)).allFinite());
  EXPECT_TRUE(camera.CamFromImg(Eigen::Vector2d(320 + 150, 240)).allFinite());
}

TEST(CameraModels, NonFiniteInputGivesNaN) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const std::vector<Camera> cameras = {
      MakeCamera(CameraModelId::kSimplePinhole, {500, 320, 240}),
      MakeCamera(CameraModelId::kPinhole, {500, 500, 320, 240}),
      MakeCamera(CameraModelId::kSimpleRadial, {500, 320, 240, -0.1}),
      MakeCamera(CameraModelId::kRadial, {500, 320, 240, -0.1, 0.01}),
      MakeCamera(CameraModelId::kOpenCV,
                 {500, 500, 320, 240, -0.1, 0.01, 1e-3, -5e-4}),
      MakeCamera(CameraModelId::kOpenCVFisheye,
                 {300, 300, 320, 240, 0.05, -0.01, 0.002, -0.0005}),
      MakeCamera(CameraModelId::kFullOpenCV,
                 {500, 500, 320, 240, -0.2, 0.05, 1e-3, -5e-4, -0.01, 0.05,
                  0.01, 0.001}),
  };
  for (const Camera& camera : cameras) {
    for (const Eigen::Vector2d& bad :
         {Eigen::Vector2d(kNaN, 0), Eigen::Vector2d(0, kInf),
          Eigen::Vector2d(-kInf, kNaN)}) {
      EXPECT_TRUE(camera.ImgFromCam(bad).array().isNaN().all())
          << camera.ModelName();
      EXPECT_TRUE(camera.CamFromImg(bad).array().isNaN().all())
          << camera.ModelName();
    }
    // Non-finite parameters must not hang the iteration either.
    Camera broken = camera;
    broken.params.back() = kNaN;
    EXPECT_FALSE(broken.CamFromImg(Eigen::Vector2d(100, 100)).allFinite())
        << camera.ModelName();
  }
}

}  // namespace
}  // namespace colmap_lidar
