#pragma once
// The calibration file: OpenCV FileStorage YAML, so OpenCV tools read it as they are
// (camera_matrix, distortion_coefficients, rms, per_view_reprojection_errors). Hand-eye results add
// base_T_camera (eye-to-hand) or flange_T_camera (eye-in-hand) as 4x4 matrices in millimetres.
#include <opencv2/core.hpp>

#include <optional>
#include <string>
#include <vector>

#include "core/config.hpp"
#include "core/error.hpp"
#include "core/pose.hpp"

namespace picker::calibration {

struct CalibrationFile {
  std::string kind;  // intrinsics | handeye | twopoint | homography
  // Intrinsics.
  cv::Size image_size;
  cv::Mat camera_matrix, distortion_coefficients;
  double rms_px = -1;
  int flags = 0;
  std::vector<double> per_view_errors_px;
  // Hand-eye.
  std::string setup, method;
  std::optional<Pose> base_T_camera, flange_T_camera, flange_T_board, base_T_board;
  double rms_rotation_deg = -1, rms_translation_mm = -1;
  // Pixel to world on a plane.
  cv::Mat pixel_to_world;  // 3x3 (two-point: affine, axis-aligned)
  double rms_mm = -1;
};

Status writeCalibrationFile(const std::string& path, const CalibrationFile& c);
Expected<CalibrationFile> readCalibrationFile(const std::string& path);

// camera.calibration_file, when set: base_T_camera from it (it must hold one), and the camera
// intrinsics where it holds a camera_matrix for the configured image size.
Status applyCalibrationFile(StationConfig& config);

cv::Mat toMat(const Pose& p);
Pose toPose(const cv::Mat& m);

}  // namespace picker::calibration
