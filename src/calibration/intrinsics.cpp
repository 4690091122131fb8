#include "calibration/intrinsics.hpp"

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>

#include "calibration/stats.hpp"

namespace picker::calibration {
namespace {

cv::Ptr<cv::aruco::CharucoBoard> charucoBoard(const BoardOptions& b) {
  static const std::map<std::string, cv::aruco::PREDEFINED_DICTIONARY_NAME> kDictionaries = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},   {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_5X5_50", cv::aruco::DICT_5X5_50},   {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},   {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
      {"DICT_APRILTAG_36h11", cv::aruco::DICT_APRILTAG_36h11}};
  const auto it = kDictionaries.find(b.dictionary);
  if (it == kDictionaries.end()) return nullptr;
  const double marker = b.marker_mm > 0 ? b.marker_mm : 0.7 * b.square_mm;
  return cv::aruco::CharucoBoard::create(b.inner_corners.width, b.inner_corners.height,
                                         static_cast<float>(b.square_mm), static_cast<float>(marker),
                                         cv::aruco::getPredefinedDictionary(it->second));
}

double viewRms(const ViewResult& v, const cv::Mat& K, const cv::Mat& D) {
  std::vector<cv::Point2f> projected;
  cv::projectPoints(v.object_points, v.rvec, v.tvec, K, D, projected);
  double sum = 0;
  for (size_t i = 0; i < projected.size(); ++i) {
    const cv::Point2f d = projected[i] - v.image_points[i];
    sum += d.dot(d);
  }
  return std::sqrt(sum / static_cast<double>(std::max<size_t>(1, projected.size())));
}

}  // namespace

bool detectBoard(const cv::Mat& gray, const BoardOptions& board, std::vector<cv::Point2f>& image_points,
                 std::vector<cv::Point3f>& object_points) {
  image_points.clear();
  object_points.clear();
  if (board.target == Target::kChessboard) {
    const int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE;
    if (!cv::findChessboardCorners(gray, board.inner_corners, image_points, flags)) return false;
    // The refinement window stays inside one square: up to 11 px half-size, less on small boards.
    double spacing = 1e9;
    for (size_t i = 0; i + 1 < image_points.size(); ++i)
      if ((i + 1) % static_cast<size_t>(board.inner_corners.width) != 0)
        spacing = std::min(spacing, static_cast<double>(cv::norm(image_points[i + 1] - image_points[i])));
    const int half = std::clamp(static_cast<int>(spacing * 0.5), 2, 11);
    cv::cornerSubPix(gray, image_points, cv::Size(half, half), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.0001));
    // Board frame: origin at the first corner, x along a row, y down the columns, z into the board.
    for (int r = 0; r < board.inner_corners.height; ++r)
      for (int c = 0; c < board.inner_corners.width; ++c)
        object_points.emplace_back(static_cast<float>(c * board.square_mm), static_cast<float>(r * board.square_mm), 0.f);
    return true;
  }
  const auto charuco = charucoBoard(board);
  if (!charuco) return false;
  std::vector<std::vector<cv::Point2f>> marker_corners;
  std::vector<int> marker_ids;
  cv::aruco::detectMarkers(gray, charuco->dictionary, marker_corners, marker_ids);
  if (marker_ids.size() < 4) return false;
  std::vector<int> ids;
  cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, gray, charuco, image_points, ids);
  if (ids.size() < 6) {
    image_points.clear();
    return false;
  }
  for (int id : ids) object_points.push_back(charuco->chessboardCorners[static_cast<size_t>(id)]);
  return true;
}

namespace {
// Each image read and its board looked for, into r.views; the board must be in most of them.
Status readViews(const std::vector<std::string>& image_files, const IntrinsicsOptions& o, IntrinsicsResult& r) {
  for (const auto& file : image_files) {
    const cv::Mat gray = cv::imread(file, cv::IMREAD_GRAYSCALE);
    if (gray.empty()) return Error{file + ": not a readable image"};
    if (r.image_size.area() == 0) r.image_size = gray.size();
    if (gray.size() != r.image_size)
      return Error{file + ": image is " + std::to_string(gray.cols) + "x" + std::to_string(gray.rows) +
                   ", the first view is " + std::to_string(r.image_size.width) + "x" +
                   std::to_string(r.image_size.height)};
    ViewResult v;
    v.file = file;
    v.found = detectBoard(gray, o.board, v.image_points, v.object_points);
    r.views_found += v.found ? 1 : 0;
    r.views.push_back(std::move(v));
  }
  const double found_fraction = static_cast<double>(r.views_found) / static_cast<double>(r.views.size());
  if (found_fraction < o.min_found_fraction || r.views_found < o.min_views) {
    std::string missing;
    for (const auto& v : r.views)
      if (!v.found) missing += (missing.empty() ? "" : ", ") + v.file;
    return Error{"board not found in most views: found in " + std::to_string(r.views_found) + " of " +
                 std::to_string(r.views.size()) + " (need " + std::to_string(o.min_views) + " and " +
                 std::to_string(static_cast<int>(o.min_found_fraction * 100)) + "%); not found in: " + missing};
  }
  return success();
}

// The intrinsics from every view the board was found in (less the outliers, with skip_outliers),
// and each view's pose and error under them.
void solveIntrinsics(IntrinsicsResult& r, bool skip_outliers) {
  std::vector<std::vector<cv::Point2f>> image_points;
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<ViewResult*> used;
  for (auto& v : r.views) {
    v.used = v.found && !(skip_outliers && v.outlier);
    if (!v.used) continue;
    image_points.push_back(v.image_points);
    object_points.push_back(v.object_points);
    used.push_back(&v);
  }
  r.camera_matrix = cv::Mat::eye(3, 3, CV_64F);  // fx/fy = 1 for the fixed aspect ratio
  r.distortion_coefficients = cv::Mat();
  std::vector<cv::Mat> rvecs, tvecs;
  r.rms_px = cv::calibrateCamera(object_points, image_points, r.image_size, r.camera_matrix, r.distortion_coefficients,
                                 rvecs, tvecs, r.flags);
  r.views_used = static_cast<int>(used.size());
  for (size_t i = 0; i < used.size(); ++i) {
    used[i]->rvec = rvecs[i];
    used[i]->tvec = tvecs[i];
    used[i]->error_px = viewRms(*used[i], r.camera_matrix, r.distortion_coefficients);
  }
}

// Views whose error is far over the median marked outliers, each with a warning; their count.
int markOutliers(IntrinsicsResult& r, const IntrinsicsOptions& o) {
  std::vector<double> errors;
  for (const auto& v : r.views)
    if (v.used) errors.push_back(v.error_px);
  const double med = median(errors);
  int outliers = 0;
  for (auto& v : r.views) {
    v.outlier = v.used && v.error_px > o.outlier_factor * med && v.error_px > o.outlier_min_px;
    if (!v.outlier) continue;
    ++outliers;
    char line[256];
    std::snprintf(line, sizeof line, "%s: outlier view, %.3f px against a median of %.3f px%s", v.file.c_str(),
                  v.error_px, med, o.drop_outliers ? " (dropped)" : "");
    r.warnings.push_back(line);
  }
  return outliers;
}
}  // namespace

Expected<IntrinsicsResult> calibrateIntrinsics(const std::vector<std::string>& image_files,
                                               const IntrinsicsOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (o.board.target == Target::kCharuco && !charucoBoard(o.board))
    return Error{"unknown ArUco dictionary '" + o.board.dictionary + "'"};
  if (o.board.inner_corners.width < 2 || o.board.inner_corners.height < 2 || o.board.square_mm <= 0)
    return Error{"board must have at least 2 x 2 corners and a positive square size"};
  if (static_cast<int>(image_files.size()) < o.min_views)
    return Error{"too few views: " + std::to_string(image_files.size()) + " images given, at least " +
                 std::to_string(o.min_views) + " needed"};
  IntrinsicsResult r;
  if (auto read = readViews(image_files, o, r); !read) return read.error();
  r.flags = (o.fix_aspect_ratio ? cv::CALIB_FIX_ASPECT_RATIO : 0) |
            (o.fix_principal_point ? cv::CALIB_FIX_PRINCIPAL_POINT : 0) |
            (o.zero_tangential ? cv::CALIB_ZERO_TANGENT_DIST : 0) | (o.rational_model ? cv::CALIB_RATIONAL_MODEL : 0);
  solveIntrinsics(r, false);
  const int outliers = markOutliers(r, o);
  if (o.drop_outliers && outliers > 0) {
    if (r.views_found - outliers < o.min_views)
      return Error{"too few views left after dropping " + std::to_string(outliers) + " outliers: " +
                   std::to_string(r.views_found - outliers) + ", at least " + std::to_string(o.min_views) + " needed"};
    solveIntrinsics(r, true);
    // A dropped view's error under the new intrinsics, with its pose found again under them.
    for (auto& v : r.views)
      if (v.outlier && cv::solvePnP(v.object_points, v.image_points, r.camera_matrix, r.distortion_coefficients, v.rvec,
                                    v.tvec, true))
        v.error_px = viewRms(v, r.camera_matrix, r.distortion_coefficients);
  }
  if (!r.distortion_coefficients.empty()) r.distortion_coefficients = r.distortion_coefficients.reshape(1, 1);
  r.elapsed_ms = millisSince(t0);
  if (!(r.rms_px <= o.max_rms_px)) {
    char msg[200];
    std::snprintf(msg, sizeof msg, "reprojection error %.3f px is over the %.3f px limit: refusing this calibration",
                  r.rms_px, o.max_rms_px);
    return Error{msg};
  }
  return r;
}

Expected<DepthBiasResult> fitDepthBias(const std::vector<DepthSample>& samples, const DepthBiasOptions& o) {
  if (static_cast<int>(samples.size()) < o.min_samples)
    return Error{"depth bias: " + std::to_string(samples.size()) + " plane measurements, at least " +
                 std::to_string(o.min_samples) + " needed"};
  double lo = 1e18, hi = -1e18;
  for (const auto& s : samples) {
    if (!(s.known_mm > 0) || !(s.measured_mm > 0)) return Error{"depth bias: distances must be positive"};
    lo = std::min(lo, s.known_mm);
    hi = std::max(hi, s.known_mm);
  }
  if (hi - lo < o.min_span_mm)
    return Error{"depth bias: known distances span " + std::to_string(static_cast<int>(hi - lo)) + " mm, at least " +
                 std::to_string(static_cast<int>(o.min_span_mm)) + " mm needed"};
  // Least squares of known = scale * measured + offset.
  cv::Mat A(static_cast<int>(samples.size()), 2, CV_64F), b(static_cast<int>(samples.size()), 1, CV_64F);
  for (int i = 0; i < A.rows; ++i) {
    A.at<double>(i, 0) = samples[static_cast<size_t>(i)].measured_mm;
    A.at<double>(i, 1) = 1.0;
    b.at<double>(i) = samples[static_cast<size_t>(i)].known_mm;
  }
  cv::Mat x;
  cv::solve(A, b, x, cv::DECOMP_SVD);
  DepthBiasResult r;
  r.scale = x.at<double>(0);
  r.offset_mm = x.at<double>(1);
  double sum = 0;
  for (const auto& s : samples) {
    const double res = r.scale * s.measured_mm + r.offset_mm - s.known_mm;
    r.residuals_mm.push_back(res);
    sum += res * res;
    r.max_residual_mm = std::max(r.max_residual_mm, std::abs(res));
  }
  r.rms_residual_mm = std::sqrt(sum / static_cast<double>(samples.size()));
  if (r.max_residual_mm > o.max_residual_mm) {
    char msg[200];
    std::snprintf(msg, sizeof msg, "depth bias: a residual of %.2f mm is over the %.2f mm limit (not a linear bias)",
                  r.max_residual_mm, o.max_residual_mm);
    return Error{msg};
  }
  return r;
}

Expected<double> centralPlaneDepthMm(const cv::Mat& depth, double depth_unit_mm, double window_fraction) {
  if (depth.empty() || depth.type() != CV_16UC1) return Error{"depth image must be 16-bit single channel"};
  const int w = std::max(1, static_cast<int>(depth.cols * window_fraction));
  const int h = std::max(1, static_cast<int>(depth.rows * window_fraction));
  const cv::Mat roi = depth(cv::Rect((depth.cols - w) / 2, (depth.rows - h) / 2, w, h));
  std::vector<double> values;
  for (int y = 0; y < roi.rows; ++y)
    for (int x = 0; x < roi.cols; ++x)
      if (const uint16_t d = roi.at<uint16_t>(y, x); d > 0) values.push_back(d * depth_unit_mm);
  if (values.size() < static_cast<size_t>(w * h / 4)) return Error{"depth image: too few valid pixels in the centre"};
  return median(values);
}

}  // namespace picker::calibration
