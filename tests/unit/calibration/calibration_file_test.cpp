// The calibration file: OpenCV YAML round trip, and what pickerd takes from it.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "calibration/calibration_file.hpp"
#include "unit/temp_dir.hpp"

namespace picker::calibration {
namespace {

CalibrationFile sample() {
  CalibrationFile c;
  c.kind = "handeye";
  c.image_size = {512, 424};
  c.camera_matrix = (cv::Mat_<double>(3, 3) << 366.1, 0, 255.2, 0, 366.3, 204.9, 0, 0, 1);
  c.distortion_coefficients = (cv::Mat_<double>(1, 5) << 0.01, -0.02, 0.001, 0.0005, 0.003);
  c.rms_px = 0.21;
  c.setup = "eye-to-hand";
  c.method = "park+lm";
  c.base_T_camera = poseFromXyzRpyDeg({501.2, -0.4, 999.1}, {179.9, 0.05, 0.2});
  c.flange_T_board = poseFromXyzRpyDeg({15, -10, 40}, {180, 0, 3});
  c.rms_rotation_deg = 0.03;
  c.rms_translation_mm = 0.4;
  return c;
}

// Found by the calibration fuzzer (tests/fuzz): OpenCV's FileStorage threw a std::exception that
// is not a cv::Exception out of the loader, and the process ended.
TEST(CalibrationFile, WhatOpenCvThrowsOnAMalformedFileIsItsError) {
  const std::string path = PICKER_SOURCE_DIR "/tests/fuzz/regressions/calibration_exception_in_filestorage.yml";
  auto c = readCalibrationFile(path);
  if (!c) {
    EXPECT_NE(c.error().message.find(path), std::string::npos) << c.error().message;
  }
}

TEST(CalibrationFile, RoundTripsThroughOpenCvYaml) {
  TempDir dir;
  const std::string path = (dir.path / "cal.yaml").string();
  ASSERT_TRUE(writeCalibrationFile(path, sample()));
  std::ifstream in(path);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.rfind("%YAML:1.0", 0), 0u);
  for (const char* key : {"camera_matrix: !!opencv-matrix", "distortion_coefficients: !!opencv-matrix", "rms: ",
                          "base_T_camera: !!opencv-matrix", "translation_unit: mm"})
    EXPECT_NE(text.find(key), std::string::npos) << key;
  auto c = readCalibrationFile(path);
  ASSERT_TRUE(c) << c.error().message;
  EXPECT_EQ(c->kind, "handeye");
  EXPECT_EQ(c->method, "park+lm");
  EXPECT_NEAR(c->camera_matrix.at<double>(1, 2), 204.9, 1e-12);
  ASSERT_TRUE(c->base_T_camera);
  EXPECT_TRUE(c->base_T_camera->isApprox(*sample().base_T_camera, 1e-12));
  EXPECT_NEAR(c->rms_translation_mm, 0.4, 1e-12);
}

TEST(CalibrationFile, PickerdTakesBaseTCameraAndIntrinsics) {
  TempDir dir;
  const std::string path = (dir.path / "cal.yaml").string();
  ASSERT_TRUE(writeCalibrationFile(path, sample()));
  StationConfig config;
  config.camera.calibration_file = path;
  config.camera.base_T_camera = config.camera.mount_base_T_camera = poseFromXyzRpyDeg({500, 0, 1000}, {180, 0, 0});
  ASSERT_TRUE(applyCalibrationFile(config));
  EXPECT_TRUE(config.camera.base_T_camera.isApprox(*sample().base_T_camera, 1e-12));
  EXPECT_FALSE(config.camera.mount_base_T_camera.isApprox(config.camera.base_T_camera, 1e-6));  // the sim stays put
  EXPECT_DOUBLE_EQ(config.camera.intrinsics.fx, 366.1);
  EXPECT_DOUBLE_EQ(config.camera.intrinsics.k2, -0.02);
}

TEST(CalibrationFile, RefusesAFileWithoutHandEyeOrForAnotherImageSize) {
  TempDir dir;
  const std::string path = (dir.path / "cal.yaml").string();
  CalibrationFile only_intrinsics = sample();
  only_intrinsics.base_T_camera.reset();
  ASSERT_TRUE(writeCalibrationFile(path, only_intrinsics));
  StationConfig config;
  config.camera.calibration_file = path;
  auto s = applyCalibrationFile(config);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("holds no base_T_camera"), std::string::npos) << s.error().message;
  CalibrationFile other = sample();
  other.image_size = {640, 480};
  ASSERT_TRUE(writeCalibrationFile(path, other));
  s = applyCalibrationFile(config);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("is for 640x480 images, the camera gives 512x424"), std::string::npos);
  std::ofstream(path) << "%YAML:1.0\nbase_T_camera: [1, 2\n";
  s = applyCalibrationFile(config);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("camera.calibration_file"), std::string::npos);
}

}  // namespace
}  // namespace picker::calibration
