// Two-point marking (Eq. 3-4) with Hough circles on a drawn image; homography from 4+ points.
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>

#include "calibration/pixel_to_world.hpp"

namespace picker::calibration {
namespace {

TEST(TwoPoint, HoughFindsBothMarksAndEq3And4MapPixelsToTheRobot) {
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(200));
  cv::circle(img, {80, 60}, 18, cv::Scalar(20), cv::FILLED);
  cv::circle(img, {560, 420}, 18, cv::Scalar(20), cv::FILLED);
  auto marks = findTwoMarks(img, CircleOptions{});
  ASSERT_TRUE(marks) << marks.error().message;
  EXPECT_NEAR(marks->first.x, 80, 1.0);
  EXPECT_NEAR(marks->first.y, 60, 1.0);
  EXPECT_NEAR(marks->second.x, 560, 1.0);
  EXPECT_NEAR(marks->second.y, 420, 1.0);
  // A camera with 0.5 mm per pixel whose image u runs along robot x and v along robot -y.
  auto world = [](cv::Point2d px) { return cv::Point2d(300 + 0.5 * px.x, 200 - 0.5 * px.y); };
  auto r = twoPoint(marks->first, world(marks->first), marks->second, world(marks->second));
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_NEAR(r->xbar, 0.5, 1e-9);
  EXPECT_NEAR(r->ybar, -0.5, 1e-9);
  EXPECT_NEAR(r->x_range, 300, 1e-6);
  EXPECT_NEAR(r->y_range, 200, 1e-6);
  const cv::Point2d p = r->toWorld({320, 240});
  EXPECT_NEAR(p.x, 460, 1e-6);
  EXPECT_NEAR(p.y, 80, 1e-6);
}

TEST(TwoPoint, RefusesMarksNotOnTheDiagonalAndOtherThanTwoCircles) {
  auto r = twoPoint({100, 100}, {0, 0}, {400, 110}, {150, 5});
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("too close in u or v"), std::string::npos);
  cv::Mat img(480, 640, CV_8UC1, cv::Scalar(200));
  cv::circle(img, {80, 60}, 18, cv::Scalar(20), cv::FILLED);
  auto one = findTwoMarks(img, CircleOptions{});
  ASSERT_FALSE(one);
  EXPECT_NE(one.error().message.find("expected exactly 2 circular marks, found 1"), std::string::npos);
}

TEST(Homography, RecoversATiltedPlaneMappingWithItsErrorReport) {
  const cv::Matx33d truth(0.4, 0.05, 100, -0.03, 0.45, 50, 1e-5, 2e-5, 1);
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0, 0.1);
  std::vector<cv::Point2d> px, world;
  for (int u = 50; u <= 600; u += 110)
    for (int v = 40; v <= 440; v += 100) {
      const cv::Vec3d w = truth * cv::Vec3d(u, v, 1);
      px.emplace_back(u, v);
      world.emplace_back(w[0] / w[2] + noise(rng), w[1] / w[2] + noise(rng));
    }
  auto r = homography(px, world, HomographyOptions{});
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_LT(r->rms_mm, 0.2);
  EXPECT_EQ(r->errors_mm.size(), px.size());
  const cv::Vec3d w = truth * cv::Vec3d(333, 222, 1);
  const cv::Point2d p = r->toWorld({333, 222});
  EXPECT_NEAR(p.x, w[0] / w[2], 0.2);
  EXPECT_NEAR(p.y, w[1] / w[2], 0.2);
}

TEST(Homography, RefusesTooFewCollinearOrInconsistentPoints) {
  auto few = homography({{0, 0}, {1, 0}, {0, 1}}, {{0, 0}, {1, 0}, {0, 1}}, HomographyOptions{});
  ASSERT_FALSE(few);
  EXPECT_NE(few.error().message.find("3 points, at least 4"), std::string::npos);
  auto line = homography({{0, 0}, {100, 100}, {200, 200}, {300, 300}}, {{0, 0}, {1, 1}, {2, 2}, {3, 3}}, HomographyOptions{});
  ASSERT_FALSE(line);
  EXPECT_NE(line.error().message.find("on one line"), std::string::npos);
  std::vector<cv::Point2d> px = {{0, 0}, {400, 0}, {400, 300}, {0, 300}, {200, 150}};
  std::vector<cv::Point2d> w = {{0, 0}, {200, 0}, {200, 150}, {0, 150}, {130, 75}};  // the centre 30 mm off
  auto bad = homography(px, w, HomographyOptions{});
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("over the 2.00 mm limit"), std::string::npos) << bad.error().message;
}

}  // namespace
}  // namespace picker::calibration
