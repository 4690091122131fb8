#include "calibration/report.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace picker::calibration {
namespace {

std::string format(const char* fmt, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, a, b, c, d);
  return buf;
}

std::string poseLine(const Pose& p) {
  const Eigen::Vector3d t = p.translation(), r = rpyDegFromRotation(p.linear());
  char buf[256];
  std::snprintf(buf, sizeof buf, "position_mm [%.3f, %.3f, %.3f], rpy_deg [%.4f, %.4f, %.4f]", t.x(), t.y(), t.z(), r.x(),
                r.y(), r.z());
  return buf;
}

}  // namespace

std::string intrinsicsReport(const IntrinsicsResult& r) {
  std::string s = "picker calib intrinsics\n";
  s += format("image %.0f x %.0f\n", r.image_size.width, r.image_size.height);
  s += format("board found in %.0f of %.0f views, %.0f used\n", r.views_found, static_cast<double>(r.views.size()),
              r.views_used);
  const cv::Mat& K = r.camera_matrix;
  s += format("fx %.3f  fy %.3f  cx %.3f  cy %.3f\n", K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2),
              K.at<double>(1, 2));
  s += "distortion";
  for (int i = 0; i < r.distortion_coefficients.cols; ++i) s += format(" %.6f", r.distortion_coefficients.at<double>(i));
  s += format("\nRMS reprojection error %.4f px (calibrateCamera flags %.0f)\nper view:\n", r.rms_px, r.flags);
  for (const auto& v : r.views) {
    s += "  " + std::filesystem::path(v.file).filename().string() + ": ";
    if (!v.found)
      s += "board not found\n";
    else
      s += format("%.4f px", v.error_px) + (v.outlier ? "  OUTLIER" : "") + (v.used ? "" : "  (not used)") + "\n";
  }
  for (const auto& w : r.warnings) s += "warning: " + w + "\n";
  s += format("elapsed %.0f ms\n", r.elapsed_ms);
  return s;
}

std::string handEyeReport(const HandEyeResult& r, HandEyeSetup setup) {
  const bool to_hand = setup == HandEyeSetup::kEyeToHand;
  std::string s = std::string("picker calib handeye (") + name(setup) + ")\n";
  s += "method            rms rotation   rms translation\n";
  for (const auto& m : r.methods) {
    char buf[128];
    std::snprintf(buf, sizeof buf, "  %-14s %10.4f deg %12.3f mm%s\n", m.method.c_str(), m.rms_rotation_deg,
                  m.rms_translation_mm, m.method == r.chosen_method ? "  <- most consistent" : "");
    s += buf;
  }
  s += "result: " + r.best.method + (r.refined ? " (refined jointly by Levenberg-Marquardt)" : "") + "\n";
  s += std::string(to_hand ? "  base_T_camera   " : "  flange_T_camera ") + poseLine(r.best.camera) + "\n";
  s += std::string(to_hand ? "  flange_T_board  " : "  base_T_board    ") + poseLine(r.best.board) + "\n";
  s += format("  rms residual %.4f deg, %.3f mm\nper pose residual:\n", r.best.rms_rotation_deg, r.best.rms_translation_mm);
  for (size_t i = 0; i < r.best.residuals.size(); ++i)
    s += format("  %3.0f: %.4f deg  %.3f mm\n", static_cast<double>(i), r.best.residuals[i].rotation_deg,
                r.best.residuals[i].translation_mm);
  s += format("elapsed %.0f ms\n", r.elapsed_ms);
  return s;
}

cv::Mat barChart(const std::vector<double>& values, const std::vector<std::string>& labels, const std::string& title,
                 const std::string& unit, double limit, cv::Size size) {
  cv::Mat img(size, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 60, right = 20, top = 40, bottom = 70;
  const int w = size.width - left - right, h = size.height - top - bottom;
  double top_value = limit > 0 ? limit * 1.2 : 0;
  for (double v : values) top_value = std::max(top_value, v * 1.1);
  if (top_value <= 0) top_value = 1;
  cv::putText(img, title, {left, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {0, 0, 0}, 1, cv::LINE_AA);
  cv::line(img, {left, top}, {left, top + h}, {0, 0, 0});
  cv::line(img, {left, top + h}, {left + w, top + h}, {0, 0, 0});
  for (int k = 0; k <= 4; ++k) {
    const double v = top_value * k / 4;
    const int y = top + h - static_cast<int>(h * k / 4.0);
    cv::putText(img, format("%.2f", v), {4, y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
  }
  cv::putText(img, unit, {4, top - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
  const int n = static_cast<int>(values.size());
  for (int i = 0; i < n; ++i) {
    const int x0 = left + w * i / std::max(1, n) + 2, x1 = left + w * (i + 1) / std::max(1, n) - 2;
    const int y = top + h - static_cast<int>(h * values[static_cast<size_t>(i)] / top_value);
    const bool over = limit > 0 && values[static_cast<size_t>(i)] > limit;
    cv::rectangle(img, {x0, y}, {x1, top + h}, over ? cv::Scalar(40, 40, 220) : cv::Scalar(180, 120, 40), cv::FILLED);
    if (i < static_cast<int>(labels.size())) {
      cv::Mat text(14, 62, CV_8UC3, cv::Scalar(255, 255, 255));  // fits the bottom margin once turned
      cv::putText(text, labels[static_cast<size_t>(i)], {0, 11}, cv::FONT_HERSHEY_SIMPLEX, 0.35, {0, 0, 0}, 1, cv::LINE_AA);
      cv::rotate(text, text, cv::ROTATE_90_COUNTERCLOCKWISE);
      const int cx = std::clamp((x0 + x1) / 2 - 7, 0, size.width - text.cols);
      const int cy = top + h + 2;
      const cv::Rect dst(cx, cy, text.cols, std::min(text.rows, size.height - cy));
      text(cv::Rect(0, 0, dst.width, dst.height)).copyTo(img(dst));
    }
  }
  if (limit > 0) {
    const int y = top + h - static_cast<int>(h * limit / top_value);
    for (int x = left; x < left + w; x += 12) cv::line(img, {x, y}, {std::min(x + 6, left + w), y}, {0, 0, 200});
  }
  return img;
}

cv::Mat intrinsicsPicture(const IntrinsicsResult& r, const BoardOptions& board) {
  cv::Mat view;
  for (const auto& v : r.views) {
    if (!v.used) continue;
    view = cv::imread(v.file, cv::IMREAD_COLOR);
    if (view.empty()) continue;
    if (board.target == Target::kChessboard) {
      cv::drawChessboardCorners(view, board.inner_corners, v.image_points, true);
    } else {
      for (const auto& p : v.image_points) cv::circle(view, p, 4, {0, 0, 255}, 2);
    }
    std::vector<cv::Point2f> projected;
    cv::projectPoints(v.object_points, v.rvec, v.tvec, r.camera_matrix, r.distortion_coefficients, projected);
    for (const auto& p : projected) cv::drawMarker(view, p, {0, 255, 0}, cv::MARKER_CROSS, 6, 1);
    cv::putText(view, std::filesystem::path(v.file).filename().string(), {10, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.6,
                {0, 0, 255}, 1, cv::LINE_AA);
    break;
  }
  std::vector<double> errors;
  std::vector<std::string> labels;
  for (const auto& v : r.views) {
    errors.push_back(v.found ? v.error_px : 0);
    labels.push_back(std::filesystem::path(v.file).stem().string());
  }
  const int h = std::max(480, view.rows);
  cv::Mat chart = barChart(errors, labels, format("per-view reprojection error, RMS %.3f px", r.rms_px), "px",
                           r.rms_px, {640, h});
  if (view.empty()) return chart;
  cv::Mat left(h, view.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  view.copyTo(left(cv::Rect(0, 0, view.cols, view.rows)));
  cv::Mat out;
  cv::hconcat(left, chart, out);
  return out;
}

cv::Mat handEyePicture(const HandEyeResult& r) {
  std::vector<double> rot, trans;
  std::vector<std::string> labels;
  for (size_t i = 0; i < r.best.residuals.size(); ++i) {
    rot.push_back(r.best.residuals[i].rotation_deg);
    trans.push_back(r.best.residuals[i].translation_mm);
    labels.push_back(std::to_string(i));
  }
  cv::Mat a = barChart(rot, labels, "per-pose rotation residual (" + r.best.method + ")", "deg", r.best.rms_rotation_deg);
  cv::Mat b = barChart(trans, labels, "per-pose translation residual", "mm", r.best.rms_translation_mm);
  cv::Mat out;
  cv::hconcat(a, b, out);
  return out;
}

}  // namespace picker::calibration
