#pragma once
// The conveyor station's orientation stage, as the screwdriver-bit seed does it and one step
// further: inside a detection box, Gaussian smoothing, Canny, the part's outer contour and its
// minimum-area rectangle give the axis; the angle is the seed's Eq. 9, in [0, 180). The heading
// (which way the tip points) comes from the silhouette's width along that axis: a bit's shank end
// is its widest.
#include <opencv2/core.hpp>

#include <string>

namespace picker::conveyor {

struct OrientationOptions {
  double blur_sigma_px = 1.2;
  double canny_low = 30, canny_high = 90;
  int pad_px = 6;           // around the box: a box that clips the part's end loses no edge
  double end_share = 0.25;  // of the length, at each end, whose widths are compared for the heading
};

struct BitOrientation {
  bool found = false;
  std::string why_not;
  cv::RotatedRect rect;     // the minimum-area rectangle, image pixels
  cv::Point2d center_px;    // the middle of its length
  double angle_deg = 0;     // Eq. 9: the long axis counter-clockwise from the image's x axis as seen (y up), [0, 180)
  double heading_deg = 0;   // from the wide end (shank) to the narrow one (tip), same convention, [0, 360)
  double length_px = 0, width_px = 0;
  double end_widths_px[2] = {0, 0};  // mean width at the end the angle points away from, and at the other
  double elapsed_ms = 0;
};

BitOrientation orientBit(const cv::Mat& bgr, const cv::Rect& box, const OrientationOptions& options = {});

}  // namespace picker::conveyor
