#include "calibration/pixel_to_world.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>

namespace picker::calibration {

std::vector<cv::Vec3f> findCircles(const cv::Mat& gray, const CircleOptions& o) {
  cv::Mat blurred;
  cv::GaussianBlur(gray, blurred, cv::Size(9, 9), 2);
  std::vector<cv::Vec3f> circles;
  cv::HoughCircles(blurred, circles, cv::HOUGH_GRADIENT, 1, std::max(10.0, 2 * o.min_radius_px), o.canny_high,
                   o.accumulator, static_cast<int>(o.min_radius_px), static_cast<int>(o.max_radius_px));
  return circles;
}

Expected<std::pair<cv::Point2d, cv::Point2d>> findTwoMarks(const cv::Mat& gray, const CircleOptions& o) {
  if (gray.empty() || gray.type() != CV_8UC1) return Error{"two-point: the image must be 8-bit grey"};
  const auto circles = findCircles(gray, o);
  if (circles.size() != 2)
    return Error{"two-point: expected exactly 2 circular marks, found " + std::to_string(circles.size()) +
                 " (adjust --min-radius/--max-radius or the lighting)"};
  cv::Point2d a(circles[0][0], circles[0][1]), b(circles[1][0], circles[1][1]);
  if (a.x + a.y > b.x + b.y) std::swap(a, b);
  return std::make_pair(a, b);
}

Expected<TwoPointResult> twoPoint(const cv::Point2d& pa, const cv::Point2d& wa, const cv::Point2d& pb,
                                  const cv::Point2d& wb, const TwoPointOptions& o) {
  if (std::abs(pb.x - pa.x) < o.min_pixel_span || std::abs(pb.y - pa.y) < o.min_pixel_span)
    return Error{"two-point: the marks are too close in u or v (" + std::to_string(static_cast<int>(pb.x - pa.x)) + ", " +
                 std::to_string(static_cast<int>(pb.y - pa.y)) + " px); put them on the image diagonal"};
  if (std::hypot(wb.x - wa.x, wb.y - wa.y) < 1.0)
    return Error{"two-point: the two robot positions are the same point"};
  TwoPointResult r;
  r.xbar = (wb.x - wa.x) / (pb.x - pa.x);  // Eq. 3
  r.ybar = (wb.y - wa.y) / (pb.y - pa.y);
  r.x_range = wb.x - r.xbar * pb.x;  // Eq. 4
  r.y_range = wb.y - r.ybar * pb.y;
  return r;
}

cv::Point2d HomographyResult::toWorld(const cv::Point2d& px) const {
  const cv::Mat p = H * (cv::Mat_<double>(3, 1) << px.x, px.y, 1.0);
  return {p.at<double>(0) / p.at<double>(2), p.at<double>(1) / p.at<double>(2)};
}

Expected<HomographyResult> homography(const std::vector<cv::Point2d>& pixels, const std::vector<cv::Point2d>& world,
                                      const HomographyOptions& o) {
  if (pixels.size() != world.size())
    return Error{"homography: " + std::to_string(pixels.size()) + " pixel points but " + std::to_string(world.size()) +
                 " world points"};
  if (pixels.size() < 4) return Error{"homography: " + std::to_string(pixels.size()) + " points, at least 4 needed"};
  // Degenerate: three or more of the points on one line leave the mapping undetermined.
  cv::Mat centred(static_cast<int>(pixels.size()), 2, CV_64F);
  cv::Point2d mean(0, 0);
  for (const auto& p : pixels) mean += p;
  mean *= 1.0 / static_cast<double>(pixels.size());
  for (int i = 0; i < centred.rows; ++i) {
    centred.at<double>(i, 0) = pixels[static_cast<size_t>(i)].x - mean.x;
    centred.at<double>(i, 1) = pixels[static_cast<size_t>(i)].y - mean.y;
  }
  cv::Mat w;
  cv::SVD::compute(centred, w);
  if (w.at<double>(1) < 1e-3 * w.at<double>(0) || w.at<double>(1) < 1.0)
    return Error{"homography: the pixel points lie on one line"};
  HomographyResult r;
  cv::Mat mask;
  r.H = cv::findHomography(pixels, world, o.ransac_threshold_mm > 0 ? cv::RANSAC : 0, o.ransac_threshold_mm, mask);
  if (r.H.empty()) return Error{"homography: no mapping fits these points"};
  double sum = 0;
  for (size_t i = 0; i < pixels.size(); ++i) {
    const cv::Point2d d = r.toWorld(pixels[i]) - world[i];
    const double e = std::hypot(d.x, d.y);
    r.errors_mm.push_back(e);
    const bool inlier = mask.empty() || mask.at<uchar>(static_cast<int>(i));
    if (inlier) {
      sum += e * e;
      ++r.inliers;
    }
    r.max_mm = std::max(r.max_mm, inlier ? e : 0.0);
  }
  r.rms_mm = std::sqrt(sum / std::max(1, r.inliers));
  if (r.rms_mm > o.max_rms_mm) {
    char msg[160];
    std::snprintf(msg, sizeof msg, "homography: RMS error %.2f mm is over the %.2f mm limit: refusing this calibration",
                  r.rms_mm, o.max_rms_mm);
    return Error{msg};
  }
  return r;
}

}  // namespace picker::calibration
