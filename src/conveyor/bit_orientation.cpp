#include "conveyor/bit_orientation.hpp"

#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <vector>

#include "core/error.hpp"

namespace picker::conveyor {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Pieces of one outline (Canny breaks it where a dark face meets the belt) lie along the biggest
// piece's rectangle, grown this much along it and across it.
constexpr float kPieceLengthGrow = 1.1f;
constexpr float kPieceWidthGrowPx = 4.f;
constexpr double kMinPiecePx = 8;  // shorter edge pieces are texture, not outline
// The silhouette's principal axis refines the rectangle's where the two agree this well; where
// they do not (a rectangle fitted to a clipped or merged outline), the rectangle's stands.
constexpr double kAxisAgreeDeg = 10;
// Less than this is no bit: an edge of the belt's texture or a shadow, not an elongated part.
constexpr double kMinLengthPx = 20;
constexpr double kMinAspect = 2.0;

double seenDeg(const cv::Point2d& u) {  // image direction (y down) -> degrees as seen (y up)
  return std::atan2(-u.y, u.x) * 180 / kPi;
}

// Into [0, period): a residue just below 0 would round to `period` itself; -0 becomes 0.
double wrap(double deg, double period) {
  deg = std::fmod(deg, period);
  if (deg < 0) deg += period;
  return deg >= period ? 0.0 : deg + 0.0;
}

// The bit's outline in the (blurred) box: the convex hull of its biggest edge piece and of the
// pieces along it.
Expected<std::vector<cv::Point>> outlineHull(cv::Mat& grey, const OrientationOptions& o) {
  cv::GaussianBlur(grey, grey, cv::Size(0, 0), o.blur_sigma_px);
  cv::Mat edges;
  cv::Canny(grey, edges, o.canny_low, o.canny_high);
  cv::dilate(edges, edges, cv::Mat());  // closes one-pixel gaps in the outline
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(edges, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  std::erase_if(contours, [](const std::vector<cv::Point>& c) { return cv::arcLength(c, false) < kMinPiecePx; });
  if (contours.empty()) return Error{"no edges in the box"};
  // The part is the biggest outline in its box; a neighbour's corner that the box clips is smaller.
  std::vector<double> hull_area(contours.size());
  for (size_t i = 0; i < contours.size(); ++i) {
    std::vector<cv::Point> h;
    cv::convexHull(contours[i], h);
    hull_area[i] = cv::contourArea(h);
  }
  const size_t main = static_cast<size_t>(std::max_element(hull_area.begin(), hull_area.end()) - hull_area.begin());
  const cv::RotatedRect first = cv::minAreaRect(contours[main]);
  const bool wide = first.size.width >= first.size.height;
  const cv::RotatedRect reach(first.center,
                              wide ? cv::Size2f(first.size.width * kPieceLengthGrow, first.size.height + kPieceWidthGrowPx)
                                   : cv::Size2f(first.size.width + kPieceWidthGrowPx, first.size.height * kPieceLengthGrow),
                              first.angle);
  cv::Point2f rc[4];
  reach.points(rc);
  const std::vector<cv::Point2f> reach_poly(rc, rc + 4);
  std::vector<cv::Point> points;
  for (size_t i = 0; i < contours.size(); ++i) {
    const cv::Moments m = cv::moments(contours[i]);
    const cv::Point2f c = m.m00 > 0 ? cv::Point2f(static_cast<float>(m.m10 / m.m00), static_cast<float>(m.m01 / m.m00))
                                    : cv::Point2f(contours[i][0]);
    if (i == main || cv::pointPolygonTest(reach_poly, c, false) >= 0)
      points.insert(points.end(), contours[i].begin(), contours[i].end());
  }
  std::vector<cv::Point> hull;
  cv::convexHull(points, hull);
  return hull;
}

// The long side of the outline's minimum-area rectangle, or the silhouette's principal axis (from
// its second moments) where the two agree within kAxisAgreeDeg: a unit vector, in pixels.
cv::Point2d longAxis(const cv::RotatedRect& rect, const cv::Moments& m) {
  cv::Point2f p[4];
  rect.points(p);
  const cv::Point2f side_a = p[1] - p[0], side_b = p[2] - p[1];
  const cv::Point2f long_side = cv::norm(side_a) >= cv::norm(side_b) ? side_a : side_b;
  cv::Point2d u(long_side.x, long_side.y);
  u /= cv::norm(u);
  const double theta = 0.5 * std::atan2(2 * m.mu11, m.mu20 - m.mu02);
  cv::Point2d axis(std::cos(theta), std::sin(theta));
  if (axis.dot(u) < 0) axis = -axis;
  if (std::acos(std::min(1.0, std::abs(axis.dot(u)))) * 180 / kPi < kAxisAgreeDeg) u = axis;
  return u;
}

// Where each pixel of the silhouette lies along u, from c.
std::vector<double> alongAxis(const cv::Mat& mask, const cv::Point2d& c, const cv::Point2d& u, size_t pixels) {
  std::vector<double> along;
  along.reserve(pixels);
  for (int v = 0; v < mask.rows; ++v)
    for (int x = 0; x < mask.cols; ++x)
      if (mask.at<uchar>(v, x)) along.push_back((cv::Point2d(x, v) - c).dot(u));
  return along;
}

}  // namespace

BitOrientation orientBit(const cv::Mat& bgr, const cv::Rect& box, const OrientationOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  BitOrientation r;
  const auto done = [&]() -> BitOrientation {
    r.elapsed_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return r;
  };
  if (bgr.empty() || box.width <= 0 || box.height <= 0) {
    r.why_not = "empty image or box";
    return done();
  }
  if (bgr.depth() != CV_8U || (bgr.channels() != 1 && bgr.channels() != 3)) {
    r.why_not = "the image is not 8-bit grey or BGR";
    return done();
  }
  const cv::Rect roi = cv::Rect(box.x - o.pad_px, box.y - o.pad_px, box.width + 2 * o.pad_px, box.height + 2 * o.pad_px) &
                       cv::Rect(0, 0, bgr.cols, bgr.rows);
  if (roi.area() <= 0) {
    r.why_not = "the box is outside the image";
    return done();
  }
  cv::Mat grey;
  if (bgr.channels() == 3) cv::cvtColor(bgr(roi), grey, cv::COLOR_BGR2GRAY);
  else grey = bgr(roi).clone();
  const auto outline = outlineHull(grey, o);
  if (!outline) {
    r.why_not = outline.error().message;
    return done();
  }
  const std::vector<cv::Point>& hull = outline.value();
  cv::Mat mask(grey.size(), CV_8U, cv::Scalar(0));
  cv::fillConvexPoly(mask, hull, cv::Scalar(255));
  r.rect = cv::minAreaRect(hull);
  r.rect.center += cv::Point2f(static_cast<float>(roi.x), static_cast<float>(roi.y));
  const cv::Moments m = cv::moments(mask, true);
  if (m.m00 <= 0) {
    r.why_not = "no silhouette";
    return done();
  }
  const cv::Point2d u = longAxis(r.rect, m);
  r.angle_deg = wrap(seenDeg(u), 180);

  // Width along the axis: pixels of the silhouette per pixel of length.
  const cv::Point2d c_local(m.m10 / m.m00, m.m01 / m.m00);
  const std::vector<double> along = alongAxis(mask, c_local, u, static_cast<size_t>(m.m00));
  const auto [lo, hi] = std::minmax_element(along.begin(), along.end());
  r.length_px = *hi - *lo + 1;
  r.width_px = static_cast<double>(along.size()) / r.length_px;
  // The middle of its length, as the truth and the gripper take it (the centroid leans to the shank).
  r.center_px = cv::Point2d(roi.x, roi.y) + c_local + u * ((*lo + *hi) / 2);
  if (r.length_px < kMinLengthPx || r.length_px < kMinAspect * r.width_px) {
    r.why_not = "no elongated part in the box (" + std::to_string(static_cast<int>(r.length_px)) + " x " +
                std::to_string(static_cast<int>(r.width_px)) + " px)";
    return done();
  }
  const double end = o.end_share * r.length_px;
  double back = 0, front = 0;  // pixels in the end behind the axis's direction, and ahead of it
  for (double s : along) {
    if (s < *lo + end) back += 1;
    if (s > *hi - end) front += 1;
  }
  r.end_widths_px[0] = back / end;
  r.end_widths_px[1] = front / end;
  // The shank is the wide end; the heading points from it to the tip.
  r.heading_deg = wrap(seenDeg(u) + (back >= front ? 0 : 180), 360);
  r.found = true;
  return done();
}

}  // namespace picker::conveyor
