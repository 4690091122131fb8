#pragma once
// Camera intrinsics from views of a planar target (chessboard or ChArUco), with per-view
// reprojection errors, outlier views flagged (and optionally dropped), and a refusal when the
// result is not good enough to run a station on. Depth cameras: the IR image is the view, and a
// depth-bias line is fitted from plane measurements at known distances.
#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "core/error.hpp"

namespace picker::calibration {

enum class Target { kChessboard, kCharuco };

struct BoardOptions {
  Target target = Target::kChessboard;
  cv::Size inner_corners{9, 6};  // chessboard: inner corners; ChArUco: squares (cols x rows)
  double square_mm = 25;
  double marker_mm = 0;           // ChArUco only: marker side (default 0.7 x square)
  std::string dictionary = "DICT_5X5_100";  // ChArUco only
};

struct IntrinsicsOptions {
  BoardOptions board;
  bool fix_aspect_ratio = false;      // fx = fy (CALIB_FIX_ASPECT_RATIO)
  bool fix_principal_point = false;   // CALIB_FIX_PRINCIPAL_POINT
  bool zero_tangential = false;       // CALIB_ZERO_TANGENT_DIST
  bool rational_model = false;        // k4..k6 (CALIB_RATIONAL_MODEL)
  int min_views = 6;
  double min_found_fraction = 0.5;    // refuse when the board is found in fewer views
  double max_rms_px = 1.0;            // refuse a result worse than this
  double outlier_factor = 3.0;        // a view is an outlier above factor x median error ...
  double outlier_min_px = 0.5;        // ... and above this
  bool drop_outliers = false;         // recalibrate without the flagged views
};

struct ViewResult {
  std::string file;
  bool found = false;
  std::vector<cv::Point2f> image_points;
  std::vector<cv::Point3f> object_points;  // board frame, mm
  double error_px = 0;                     // RMS over this view's corners
  bool outlier = false;
  bool used = false;
  cv::Mat rvec, tvec;                      // camera_T_board (tvec in mm)
};

struct IntrinsicsResult {
  cv::Size image_size;
  cv::Mat camera_matrix;            // 3x3 double
  cv::Mat distortion_coefficients;  // 1xN double (5, or 8 with the rational model)
  double rms_px = 0;                // over every corner of the used views
  int flags = 0;                    // what calibrateCamera was given
  std::vector<ViewResult> views;
  int views_found = 0, views_used = 0;
  std::vector<std::string> warnings;
  double elapsed_ms = 0;
};

// Finds the board in one grey image; sub-pixel corners. False when it is not there.
bool detectBoard(const cv::Mat& gray, const BoardOptions& board, std::vector<cv::Point2f>& image_points,
                 std::vector<cv::Point3f>& object_points);

// Every image file (sorted by the caller); errors name the file that could not be used.
Expected<IntrinsicsResult> calibrateIntrinsics(const std::vector<std::string>& image_files,
                                               const IntrinsicsOptions& options);

// Depth bias: measured plane distances against known ones, true = scale * measured + offset_mm.
struct DepthSample {
  double known_mm = 0, measured_mm = 0;
};
struct DepthBiasResult {
  double scale = 1, offset_mm = 0;
  double rms_residual_mm = 0, max_residual_mm = 0;
  std::vector<double> residuals_mm;
};
struct DepthBiasOptions {
  int min_samples = 3;
  double min_span_mm = 200;       // the known distances must span this much
  double max_residual_mm = 5;     // refuse a worse fit
};
Expected<DepthBiasResult> fitDepthBias(const std::vector<DepthSample>& samples, const DepthBiasOptions& options);

// The plane distance along the optical axis in a depth image (mm): the median depth of the
// central window, the robust figure to pair with a known distance.
Expected<double> centralPlaneDepthMm(const cv::Mat& depth_u16, double depth_unit_mm, double window_fraction = 0.2);

}  // namespace picker::calibration
