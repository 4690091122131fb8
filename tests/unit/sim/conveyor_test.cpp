// The simulated conveyor's images and their truth: what training and the conveyor benchmark rely on.
#include "sim/conveyor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <map>
#include <set>

namespace picker::sim {
namespace {

TEST(Conveyor, TwelveBitTypesThatDifferAsTheRealOnes) {
  const auto& bits = screwdriverBits();
  ASSERT_EQ(bits.size(), 12u);
  std::set<std::string> names;
  for (const auto& b : bits) names.insert(b.name);
  EXPECT_EQ(names.size(), 12u);
  const auto find = [&](const std::string& n) {
    return *std::find_if(bits.begin(), bits.end(), [&](const BitType& b) { return b.name == n; });
  };
  EXPECT_GT(find("PH2L").length_mm, find("PH2").length_mm);
  EXPECT_GT(find("PH2").length_mm, find("PH2s").length_mm);
  EXPECT_GT(find("PH3").tip_width_mm, find("PH2").tip_width_mm);
  EXPECT_GT(find("CIC10").tip_width_mm, find("CIC8").tip_width_mm);
  EXPECT_EQ(find("1s").tip, TipShape::kSlotted);
  EXPECT_EQ(find("CIC8").tip, TipShape::kTorx);
}

TEST(Conveyor, TheSameSeedGivesTheSameImage) {
  const ConveyorCameraOptions o;
  const auto a = renderConveyorImage(7, 12, o), b = renderConveyorImage(7, 12, o), c = renderConveyorImage(8, 12, o);
  ASSERT_EQ(a.bits.size(), b.bits.size());
  EXPECT_EQ(cv::norm(a.bgr, b.bgr, cv::NORM_INF), 0);
  for (size_t i = 0; i < a.bits.size(); ++i) {
    EXPECT_EQ(a.bits[i].class_id, b.bits[i].class_id);
    EXPECT_EQ(a.bits[i].heading_deg, b.bits[i].heading_deg);
  }
  EXPECT_GT(cv::norm(a.bgr, c.bgr, cv::NORM_L1), 0);
}

TEST(Conveyor, TruthIsConsistentAndEveryBitIsInsideAndApart) {
  ConveyorCameraOptions o;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const auto img = renderConveyorImage(seed, 12, o);
    EXPECT_EQ(img.bgr.cols, o.width_px);
    EXPECT_EQ(img.bgr.rows, o.height_px);
    EXPECT_GE(img.bits.size(), 10u) << "seed " << seed;  // 12 asked; a crowded draw may place fewer
    for (size_t i = 0; i < img.bits.size(); ++i) {
      const BitTruth& t = img.bits[i];
      EXPECT_GE(t.angle_deg, 0);
      EXPECT_LT(t.angle_deg, 180);
      EXPECT_GE(t.heading_deg, 0);
      EXPECT_LT(t.heading_deg, 360);
      EXPECT_NEAR(t.angle_deg, std::fmod(t.heading_deg, 180.0), 1e-9);
      // The centre lies on the steel, and the tip is where the heading points: a point 40 % of
      // the length behind it is on the shank.
      cv::Mat grey;
      cv::cvtColor(img.bgr, grey, cv::COLOR_BGR2GRAY);
      const double len = screwdriverBits()[static_cast<size_t>(t.class_id)].length_mm * o.px_per_mm;
      const cv::Point2d dir(std::cos(t.heading_deg * CV_PI / 180), -std::sin(t.heading_deg * CV_PI / 180));
      const auto at = [&](const cv::Point2d& p) { return grey.at<uchar>(cv::Point(cvRound(p.x), cvRound(p.y))); };
      EXPECT_GT(at(t.center_px), 85) << t.name << ", seed " << seed;
      EXPECT_GT(at(t.center_px - dir * (0.3 * len)), 85) << t.name << ": no shank behind the centre";
      EXPECT_GE(t.box_px.x, 0);
      EXPECT_GE(t.box_px.y, 0);
      EXPECT_LE(t.box_px.x + t.box_px.width, o.width_px);
      EXPECT_LE(t.box_px.y + t.box_px.height, o.height_px);
      EXPECT_TRUE(t.box_px.contains(cv::Point(static_cast<int>(t.center_px.x), static_cast<int>(t.center_px.y))));
      for (size_t j = i + 1; j < img.bits.size(); ++j) {
        std::vector<cv::Point2f> cross;
        EXPECT_EQ(cv::rotatedRectangleIntersection(t.obb_px, img.bits[j].obb_px, cross), cv::INTERSECT_NONE)
            << "seed " << seed << ": bits " << i << " and " << j << " overlap";
      }
    }
  }
}

// The axis as the seed measures it (Eq. 9), from the long side of the minimum-area rectangle
// around the silhouette: counter-clockwise from the image's x axis as seen, in [0, 180).
double longAxisDeg(const cv::RotatedRect& r) {
  cv::Point2f p[4];
  r.points(p);
  const cv::Point2f a = p[1] - p[0], b = p[2] - p[1];
  const cv::Point2f l = cv::norm(a) >= cv::norm(b) ? a : b;
  double deg = std::atan2(-l.y, l.x) * 180 / CV_PI;
  deg = std::fmod(deg + 360.0, 180.0);
  return deg;
}

double angleGap(double a, double b) {
  const double d = std::fmod(std::abs(a - b), 180.0);
  return std::min(d, 180 - d);
}

TEST(Conveyor, EachSilhouetteHasTheAngleAndLengthItsTruthSays) {
  // What the orientation stage will measure, measured on the picture: the rendering and the truth
  // agree on where each bit lies.
  ConveyorCameraOptions o;
  o.min_gap_mm = 8;  // a box of one bit holds no part of another
  int checked = 0;
  for (uint64_t seed = 100; seed < 110; ++seed) {
    const auto img = renderConveyorImage(seed, 8, o);
    cv::Mat grey;
    cv::cvtColor(img.bgr, grey, cv::COLOR_BGR2GRAY);
    for (const auto& t : img.bits) {
      constexpr int kBeltRingPx = 12;  // belt around the box, to know the belt's brightness here
      const cv::Rect roi = (t.box_px + cv::Size(2 * kBeltRingPx, 2 * kBeltRingPx) - cv::Point(kBeltRingPx, kBeltRingPx)) &
                           cv::Rect(0, 0, grey.cols, grey.rows);
      // Steel is anything brighter than the belt around it; the face away from the light too.
      const cv::RotatedRect near(t.obb_px.center, t.obb_px.size + cv::Size2f(8, 8), t.obb_px.angle);
      cv::Mat off_bit(grey.size(), CV_8U, cv::Scalar(255));
      {
        cv::Point2f c[4];
        near.points(c);
        std::vector<cv::Point> poly(c, c + 4);
        cv::fillConvexPoly(off_bit, poly, cv::Scalar(0));
      }
      std::vector<uchar> belt;
      for (int v = roi.y; v < roi.y + roi.height; ++v)
        for (int u = roi.x; u < roi.x + roi.width; ++u)
          if (off_bit.at<uchar>(v, u)) belt.push_back(grey.at<uchar>(v, u));
      ASSERT_FALSE(belt.empty());
      std::nth_element(belt.begin(), belt.begin() + static_cast<long>(belt.size() / 2), belt.end());
      cv::Mat bin;
      cv::threshold(grey(roi), bin, belt[belt.size() / 2] + 18, 255, cv::THRESH_BINARY);
      std::vector<std::vector<cv::Point>> contours;
      cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
      // The silhouette's points within a few millimetres of this bit: an upright box around a
      // slanted bit may hold a corner of its neighbour.
      cv::Point2f corners[4];
      near.points(corners);
      const std::vector<cv::Point2f> hull(corners, corners + 4);
      std::vector<cv::Point> points;
      for (const auto& c : contours)
        for (const auto& p : c) {
          const cv::Point q = p + roi.tl();
          if (cv::pointPolygonTest(hull, cv::Point2f(q), false) >= 0) points.push_back(q);
        }
      ASSERT_GE(points.size(), 20u) << t.name << ", seed " << seed;
      const cv::RotatedRect r = cv::minAreaRect(points);
      const double length_px = screwdriverBits()[static_cast<size_t>(t.class_id)].length_mm * o.px_per_mm;
      EXPECT_NEAR(std::max(r.size.width, r.size.height), length_px, 0.08 * length_px) << t.name << ", seed " << seed;
      EXPECT_LT(angleGap(longAxisDeg(r), t.angle_deg), 3.0) << t.name << ", seed " << seed << ": truth " << t.angle_deg;
      ++checked;
    }
  }
  EXPECT_GE(checked, 60);
}

TEST(Conveyor, ARunningBeltBlursAlongItsTravel) {
  ConveyorCameraOptions still, moving;
  still.noise_sigma = moving.noise_sigma = 0;
  moving.belt_speed_mm_s = 400;  // 400 mm/s x 8 ms = 3.2 mm of travel while the shutter is open
  const auto a = renderConveyorImage(3, 6, still), b = renderConveyorImage(3, 6, moving);
  ASSERT_EQ(a.bits.size(), b.bits.size());
  // Edges across the travel (x) soften; edges along it (y) keep.
  cv::Mat ga, gb, dxa, dxb, dya, dyb;
  cv::cvtColor(a.bgr, ga, cv::COLOR_BGR2GRAY);
  cv::cvtColor(b.bgr, gb, cv::COLOR_BGR2GRAY);
  cv::Sobel(ga, dxa, CV_32F, 1, 0);
  cv::Sobel(gb, dxb, CV_32F, 1, 0);
  cv::Sobel(ga, dya, CV_32F, 0, 1);
  cv::Sobel(gb, dyb, CV_32F, 0, 1);
  const double across = cv::norm(dxb, cv::NORM_L1) / cv::norm(dxa, cv::NORM_L1);
  const double along = cv::norm(dyb, cv::NORM_L1) / cv::norm(dya, cv::NORM_L1);
  EXPECT_LT(across, 0.75 * along) << "across the travel " << across << ", along it " << along;
}

}  // namespace
}  // namespace picker::sim

namespace picker::sim {
namespace {

// The belt carries its bits past the camera: a bit at belt (x, y) is seen at (x + travel, y),
// keeps its id, class and heading from frame to frame, and is in a frame's truth only while it shows.
TEST(SimBelt, BitsCrossTheViewWithTheTravel) {
  ConveyorCameraOptions o;
  o.belt_speed_mm_s = 100;
  const SimBelt belt(5, 20, -600, -100, o);
  ASSERT_GE(belt.bits().size(), 15u);
  for (const auto& b : belt.bits()) {
    EXPECT_GE(b.belt_mm.x, -600);
    EXPECT_LE(b.belt_mm.x, -100);
    EXPECT_LT(std::abs(b.belt_mm.y), 60);
  }
  std::map<int, int> seen;
  for (double travel = 0; travel <= 800; travel += 25) {
    const auto f = belt.frame(travel, static_cast<uint64_t>(travel));
    ASSERT_EQ(f.bgr.size(), cv::Size(640, 480));
    for (const auto& t : f.bits) {
      const auto& b = belt.bits()[static_cast<size_t>(t.id)];
      EXPECT_EQ(t.class_id, b.class_id);
      EXPECT_DOUBLE_EQ(t.heading_deg, b.heading_deg);
      EXPECT_NEAR(t.center_mm.x, b.belt_mm.x + travel, 1e-6);
      EXPECT_NEAR(t.center_mm.y, b.belt_mm.y, 1e-6);
      EXPECT_GT(t.box_px.area(), 0);
      EXPECT_TRUE(cv::Rect(0, 0, 640, 480).contains(t.box_px.tl()));
      ++seen[t.id];
    }
  }
  // Every bit crossed the whole view: 160 mm of view at 25 mm a frame is six or more frames.
  EXPECT_EQ(seen.size(), belt.bits().size());
  for (const auto& [id, n] : seen) EXPECT_GE(n, 6) << "bit " << id;
}

}  // namespace
}  // namespace picker::sim
