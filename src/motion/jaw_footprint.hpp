#pragma once
// Where a parallel gripper's fingers come down on a flat surface, and what they sweep as they
// close: the plan checks it against the neighbours it sees, the simulated cell against the bits
// that are there. All in one plane, millimetres, angles counter-clockwise from its x axis.
#include <array>
#include <cmath>
#include <vector>

#include <opencv2/core/types.hpp>
#include <opencv2/imgproc.hpp>

namespace picker::motion {

struct Jaws {
  double stroke_mm = 16;           // the open gap between the fingers
  double finger_width_mm = 8;      // across the closing axis
  double finger_thickness_mm = 3;  // along it
};

struct JawFootprint {
  cv::RotatedRect sweep;                 // between the open fingers
  std::array<cv::RotatedRect, 2> fingers;  // where each lands
};

// Fingers open about `tcp`, closing along the direction `closing_deg`.
inline JawFootprint jawFootprint(const cv::Point2d& tcp, double closing_deg, const Jaws& j) {
  const double a = closing_deg * CV_PI / 180;
  const cv::Point2d c(std::cos(a), std::sin(a));
  const double reach = j.stroke_mm / 2 + j.finger_thickness_mm / 2;
  const auto rect = [&](const cv::Point2d& at, double along_closing, double across) {
    return cv::RotatedRect(cv::Point2f(static_cast<float>(at.x), static_cast<float>(at.y)),
                           cv::Size2f(static_cast<float>(along_closing), static_cast<float>(across)),
                           static_cast<float>(closing_deg));
  };
  return {rect(tcp, j.stroke_mm, j.finger_width_mm),
          {rect(tcp + c * reach, j.finger_thickness_mm, j.finger_width_mm),
           rect(tcp - c * reach, j.finger_thickness_mm, j.finger_width_mm)}};
}

// A part's outline: `length` along `axis_deg`, `width` across, grown by `margin` on every side.
inline cv::RotatedRect outline(const cv::Point2d& centre, double axis_deg, double length, double width, double margin = 0) {
  return cv::RotatedRect(cv::Point2f(static_cast<float>(centre.x), static_cast<float>(centre.y)),
                         cv::Size2f(static_cast<float>(length + 2 * margin), static_cast<float>(width + 2 * margin)),
                         static_cast<float>(axis_deg));
}

inline bool overlaps(const cv::RotatedRect& a, const cv::RotatedRect& b) {
  std::vector<cv::Point2f> cross;
  return cv::rotatedRectangleIntersection(a, b, cross) != cv::INTERSECT_NONE;
}

}  // namespace picker::motion
