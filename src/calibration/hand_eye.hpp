#pragma once
// Hand-eye calibration from N robot poses and N board poses seen by the camera.
//   eye-to-hand (camera fixed, board on the flange):  base_T_flange_i * flange_T_board
//                                                    = base_T_camera * camera_T_board_i
//   eye-in-hand (camera on the flange, board fixed):  base_T_flange_i * flange_T_camera * camera_T_board_i
//                                                    = base_T_board
// Every AX=XB method of OpenCV (Tsai, Park, Horaud, Andreff, Daniilidis) and both AX=ZB methods
// (Shah, Li) are run; the most consistent by pose residual is kept, then both unknowns are refined
// jointly by Levenberg-Marquardt when that lowers the residual. Millimetres throughout.
#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/pose.hpp"

namespace picker::calibration {

enum class HandEyeSetup { kEyeToHand, kEyeInHand };

// The corners behind each camera_T_board, when the board poses came from images: the joint
// refinement then minimises their reprojection error (the statistically right weighting: PnP tilt
// is far less certain than PnP position across the image).
struct BoardObservations {
  cv::Matx33d camera_matrix;
  cv::Mat distortion_coefficients;
  std::vector<std::vector<cv::Point3f>> object_points;  // board frame, mm, per pose
  std::vector<std::vector<cv::Point2f>> image_points;   // px, per pose
  bool empty() const { return image_points.empty(); }
};

struct HandEyeOptions {
  HandEyeSetup setup = HandEyeSetup::kEyeToHand;
  int min_poses = 5;
  double min_rotation_deg = 10;      // the largest relative rotation must reach this
  double min_axis_spread = 0.02;     // second eigenvalue of the rotation-axis scatter (0: one axis)
  double max_rms_rotation_deg = 1.0;     // refuse a worse result
  double max_rms_translation_mm = 5.0;
  bool refine = true;
  // Poses whose residual is over outlier_factor x the median (and over the floors) are left out and
  // the solve repeated once; their residuals are still reported.
  bool reject_outliers = true;
  double outlier_factor = 4.0, outlier_min_deg = 1.0, outlier_min_mm = 5.0;
  double rotation_sigma_deg = 0.1;   // weights of the joint refinement on pose residuals
  double translation_sigma_mm = 0.5;
  BoardObservations observations;    // optional: refine on corner reprojection instead
};

struct PoseResidual {
  double rotation_deg = 0, translation_mm = 0;
};

struct HandEyeSolution {
  std::string method;
  Pose camera;  // eye-to-hand: base_T_camera; eye-in-hand: flange_T_camera
  Pose board;   // eye-to-hand: flange_T_board; eye-in-hand: base_T_board
  std::vector<PoseResidual> residuals;
  double rms_rotation_deg = 0, rms_translation_mm = 0;
  double rms_reprojection_px = -1;  // with observations
  double cost = 0;  // weighted sum of squares
};

struct HandEyeResult {
  HandEyeSolution best;               // the one to use (refined where that helped); rms over used poses
  std::vector<PoseResidual> residuals;  // every pose, outliers included
  std::vector<bool> outlier;            // per pose
  size_t used_poses = 0;
  std::vector<HandEyeSolution> methods;  // every method as it came out
  std::string chosen_method;
  bool refined = false;
  double elapsed_ms = 0;
};

// base_T_flange and camera_T_board pair up by index.
Expected<HandEyeResult> calibrateHandEye(const std::vector<Pose>& base_T_flange, const std::vector<Pose>& camera_T_board,
                                         const HandEyeOptions& options);

// Residuals of a candidate solution (the chain each pose should close).
HandEyeSolution evaluate(std::string method, const Pose& camera, const Pose& board,
                         const std::vector<Pose>& base_T_flange, const std::vector<Pose>& camera_T_board,
                         const HandEyeOptions& options);

const char* name(HandEyeSetup s);

}  // namespace picker::calibration
