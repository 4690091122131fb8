// Intrinsics on OpenCV's 13 real chessboard photos against OpenCV's published result; ChArUco on
// rendered views of a known camera; refusals; the depth-bias fit.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibration/intrinsics.hpp"
#include "unit/temp_dir.hpp"

namespace picker::calibration {
namespace {

std::vector<std::string> leftImages() {
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(std::string(PICKER_DATA_DIR) + "/opencv_calibration"))
    if (e.path().extension() == ".jpg") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

// OpenCV's published result (left_intrinsics.yml, fixed aspect ratio): fx = fy = 535.916,
// cx = 342.283, cy = 235.571, RMS 0.3926 px.
TEST(Intrinsics, OpenCvLeftImagesMatchThePublishedResult) {
  const auto files = leftImages();
  ASSERT_EQ(files.size(), 13u);
  IntrinsicsOptions o;
  o.fix_aspect_ratio = true;
  auto r = calibrateIntrinsics(files, o);
  ASSERT_TRUE(r) << r.error().message;
  const cv::Mat& K = r->camera_matrix;
  EXPECT_NEAR(K.at<double>(0, 0), 535.916, 535.916 * 0.005);
  EXPECT_NEAR(K.at<double>(1, 1), 535.916, 535.916 * 0.005);
  EXPECT_NEAR(K.at<double>(0, 2), 342.283, 2.0);
  EXPECT_NEAR(K.at<double>(1, 2), 235.571, 2.0);
  EXPECT_DOUBLE_EQ(K.at<double>(0, 0), K.at<double>(1, 1));
  EXPECT_LE(r->rms_px, 0.45);
  EXPECT_EQ(r->views_found, 13);
  EXPECT_EQ(r->image_size, cv::Size(640, 480));
  // left02 is OpenCV's own worst view (1.18 px against ~0.2): flagged, not dropped.
  int outliers = 0;
  for (const auto& v : r->views) {
    if (v.outlier) {
      ++outliers;
      EXPECT_NE(v.file.find("left02"), std::string::npos) << v.file;
    }
  }
  EXPECT_EQ(outliers, 1);
  EXPECT_EQ(r->views_used, 13);
}

TEST(Intrinsics, DroppingTheOutlierLowersTheError) {
  IntrinsicsOptions o;
  o.fix_aspect_ratio = true;
  auto all = calibrateIntrinsics(leftImages(), o);
  o.drop_outliers = true;
  auto dropped = calibrateIntrinsics(leftImages(), o);
  ASSERT_TRUE(all && dropped);
  EXPECT_EQ(dropped->views_used, 12);
  EXPECT_LT(dropped->rms_px, all->rms_px);
  EXPECT_NEAR(dropped->camera_matrix.at<double>(0, 0), 535.916, 535.916 * 0.01);
}

TEST(Intrinsics, RefusesTooFewViews) {
  auto files = leftImages();
  files.resize(3);
  auto r = calibrateIntrinsics(files, IntrinsicsOptions{});
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("too few views: 3 images given, at least 6"), std::string::npos) << r.error().message;
}

TEST(Intrinsics, RefusesWhenTheBoardIsMissingFromMostViews) {
  IntrinsicsOptions o;
  o.board.inner_corners = {7, 5};  // the wrong board: found nowhere
  auto r = calibrateIntrinsics(leftImages(), o);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("board not found in most views: found in 0 of 13"), std::string::npos)
      << r.error().message;
}

TEST(Intrinsics, RefusesAResultOverTheErrorLimit) {
  IntrinsicsOptions o;
  o.max_rms_px = 0.2;
  auto r = calibrateIntrinsics(leftImages(), o);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("over the 0.200 px limit"), std::string::npos) << r.error().message;
}

TEST(Intrinsics, RefusesUnreadableAndMismatchedImages) {
  TempDir dir;
  auto files = leftImages();
  const std::string bad = (dir.path / "broken.jpg").string();
  std::ofstream(bad) << "not a jpeg";
  files.push_back(bad);
  auto r = calibrateIntrinsics(files, IntrinsicsOptions{});
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("broken.jpg: not a readable image"), std::string::npos);
  const std::string small = (dir.path / "small.png").string();
  cv::imwrite(small, cv::Mat(100, 100, CV_8UC1, cv::Scalar(0)));
  files.back() = small;
  r = calibrateIntrinsics(files, IntrinsicsOptions{});
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("small.png: image is 100x100, the first view is 640x480"), std::string::npos);
}

// ChArUco: a board image warped into 10 views of a known pinhole camera.
TEST(Intrinsics, CharucoViewsOfAKnownCameraRecoverIt) {
  TempDir dir;
  BoardOptions b;
  b.target = Target::kCharuco;
  b.inner_corners = {7, 5};
  b.square_mm = 40;
  b.marker_mm = 30;
  auto board = cv::aruco::CharucoBoard::create(7, 5, 40.f, 30.f, cv::aruco::getPredefinedDictionary(cv::aruco::DICT_5X5_100));
  cv::Mat flat;
  board->draw(cv::Size(1400, 1000), flat, 0, 1);  // 5 px per mm... 1400 px over 280 mm
  const double px_per_mm = 1400.0 / 280.0;
  const cv::Matx33d K(800, 0, 330, 0, 800, 250, 0, 0, 1);
  std::vector<std::string> files;
  for (int i = 0; i < 10; ++i) {
    const double ax = (i % 3 - 1) * 0.35, ay = (i % 2 ? 0.3 : -0.3), az = 0.1 * i;
    cv::Mat rvec = (cv::Mat_<double>(3, 1) << ax, ay, az), R;
    cv::Rodrigues(rvec, R);
    const cv::Mat t = (cv::Mat_<double>(3, 1) << -140 + 10 * (i % 4), -100 + 8 * (i % 3), 520 + 25 * i);
    // Board-plane (mm) -> image homography: K [r1 r2 t], composed with flat-image pixels -> mm.
    cv::Mat Rt(3, 3, CV_64F);
    R.col(0).copyTo(Rt.col(0));
    R.col(1).copyTo(Rt.col(1));
    t.copyTo(Rt.col(2));
    const cv::Mat flat_to_mm = (cv::Mat_<double>(3, 3) << 1 / px_per_mm, 0, 0, 0, 1 / px_per_mm, 0, 0, 0, 1);
    const cv::Mat H = cv::Mat(K) * Rt * flat_to_mm;
    cv::Mat view;
    cv::warpPerspective(flat, view, H, cv::Size(640, 480), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(128));
    const std::string f = (dir.path / ("charuco" + std::to_string(i) + ".png")).string();
    cv::imwrite(f, view);
    files.push_back(f);
  }
  IntrinsicsOptions o;
  o.board = b;
  o.zero_tangential = true;
  auto r = calibrateIntrinsics(files, o);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_GE(r->views_found, 9);
  EXPECT_NEAR(r->camera_matrix.at<double>(0, 0), 800, 8);
  EXPECT_NEAR(r->camera_matrix.at<double>(1, 1), 800, 8);
  EXPECT_NEAR(r->camera_matrix.at<double>(0, 2), 330, 3);
  EXPECT_NEAR(r->camera_matrix.at<double>(1, 2), 250, 3);
  EXPECT_LT(r->rms_px, 0.5);
}

TEST(DepthBias, FitsScaleAndOffsetAndRefusesANonLinearBias) {
  std::vector<DepthSample> s;
  for (double d : {600.0, 900.0, 1200.0, 1500.0, 1800.0}) s.push_back({d, (d - 12.0) / 1.004});
  auto r = fitDepthBias(s, DepthBiasOptions{});
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->scale, 1.004, 1e-9);
  EXPECT_NEAR(r->offset_mm, 12.0, 1e-6);
  EXPECT_LT(r->max_residual_mm, 1e-6);
  s[2].measured_mm += 30;  // one bad plane
  auto bad = fitDepthBias(s, DepthBiasOptions{});
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("not a linear bias"), std::string::npos);
  auto few = fitDepthBias({s[0], s[1]}, DepthBiasOptions{});
  ASSERT_FALSE(few);
  EXPECT_NE(few.error().message.find("2 plane measurements, at least 3"), std::string::npos);
}

TEST(DepthBias, CentralPlaneDepthIsTheMedianOfTheCentre) {
  cv::Mat depth(424, 512, CV_16UC1, cv::Scalar(1000));
  depth(cv::Rect(250, 200, 4, 4)) = 0;      // holes are ignored
  depth(cv::Rect(240, 190, 3, 3)) = 5000;   // a speck does not move the median
  auto d = centralPlaneDepthMm(depth, 1.0);
  ASSERT_TRUE(d);
  EXPECT_DOUBLE_EQ(*d, 1000.0);
  EXPECT_FALSE(centralPlaneDepthMm(cv::Mat(10, 10, CV_8UC1), 1.0));
}

}  // namespace
}  // namespace picker::calibration
