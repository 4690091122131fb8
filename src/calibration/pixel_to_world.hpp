#pragma once
// Pixel to robot coordinates on a work plane, for 2D cameras looking down at it.
//   two-point (the screwdriver-bit cell's Eq. 3-4): two circular marks on the image diagonal,
//     found by Hough circles; the robot touched each one. x_w = x_range + xbar * u,
//     y_w = y_range + ybar * v, with xbar = (x_b - x_a) / (u_b - u_a), x_range = x_b - xbar * u_b.
//     Holds only when the image axes are parallel to the robot's x and y.
//   homography: 4 or more pixel/world pairs, any camera orientation on the plane.
#include <opencv2/core.hpp>

#include <string>
#include <vector>

#include "core/error.hpp"

namespace picker::calibration {

struct CircleOptions {
  double min_radius_px = 5, max_radius_px = 200;
  double canny_high = 100, accumulator = 30;
};
// The circles in the image, largest accumulator first (cv::HoughCircles after a Gaussian blur).
std::vector<cv::Vec3f> findCircles(const cv::Mat& gray, const CircleOptions& options);

// Two marks: the one nearest the top-left corner is A, the other B.
Expected<std::pair<cv::Point2d, cv::Point2d>> findTwoMarks(const cv::Mat& gray, const CircleOptions& options);

struct TwoPointResult {
  double xbar = 0, ybar = 0;       // mm per pixel along u and v (signed)
  double x_range = 0, y_range = 0; // mm: the world coordinates of pixel (0, 0)
  cv::Point2d toWorld(const cv::Point2d& px) const { return {x_range + xbar * px.x, y_range + ybar * px.y}; }
};
struct TwoPointOptions {
  double min_pixel_span = 50;  // |u_b - u_a| and |v_b - v_a| at least this (marks on the diagonal)
};
Expected<TwoPointResult> twoPoint(const cv::Point2d& pixel_a, const cv::Point2d& world_a, const cv::Point2d& pixel_b,
                                  const cv::Point2d& world_b, const TwoPointOptions& options = {});

struct HomographyOptions {
  double max_rms_mm = 2.0;       // refuse a worse fit
  double ransac_threshold_mm = 0;  // 0: least squares over all points; else RANSAC with this threshold
};
struct HomographyResult {
  cv::Mat H;                    // 3x3, pixel -> world (mm)
  std::vector<double> errors_mm;  // per point
  double rms_mm = 0, max_mm = 0;
  int inliers = 0;
  cv::Point2d toWorld(const cv::Point2d& px) const;
};
Expected<HomographyResult> homography(const std::vector<cv::Point2d>& pixels, const std::vector<cv::Point2d>& world_mm,
                                      const HomographyOptions& options);

}  // namespace picker::calibration
