// The conveyor's orientation stage on the simulated belt: the seed's Eq. 9 angle and the heading.
#include "conveyor/bit_orientation.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "sim/conveyor.hpp"

namespace picker::conveyor {
namespace {

double gap(double a, double b, double period) {
  const double d = std::fmod(std::abs(a - b), period);
  return std::min(d, period - d);
}

TEST(BitOrientation, EveryBitTypeAtEveryQuarterHasItsAngleAndHeading) {
  for (int cls = 0; cls < 12; ++cls)
    for (double heading : {0.0, 37.0, 90.0, 125.0, 180.0, 251.0, 300.0}) {
      sim::ConveyorCameraOptions o;
      o.fixed_class = cls;
      o.fixed_heading_deg = heading;
      const auto img = sim::renderConveyorImage(static_cast<uint64_t>(cls * 1000 + heading), 1, o);
      ASSERT_EQ(img.bits.size(), 1u);
      const auto r = orientBit(img.bgr, img.bits[0].box_px);
      ASSERT_TRUE(r.found) << r.why_not;
      const std::string what = img.bits[0].name + " at " + std::to_string(heading);
      EXPECT_LT(gap(r.angle_deg, img.bits[0].angle_deg, 180), 1.5) << what << ": " << r.angle_deg;
      EXPECT_GE(r.angle_deg, 0);
      EXPECT_LT(r.angle_deg, 180);
      EXPECT_GE(r.heading_deg, 0);
      EXPECT_LT(r.heading_deg, 360);
      EXPECT_LT(cv::norm(r.center_px - img.bits[0].center_px), 3.0) << what;  // the middle of its length
      EXPECT_LT(gap(r.heading_deg, img.bits[0].heading_deg, 360), 5) << what << ": heading " << r.heading_deg;
      const double length_px = sim::screwdriverBits()[static_cast<size_t>(cls)].length_mm * o.px_per_mm;
      EXPECT_NEAR(r.length_px, length_px, 0.04 * length_px + 4) << what;  // the outline, dilated by a pixel
    }
}

TEST(BitOrientation, ABoxThatClipsANeighbourStillGivesItsOwnBit) {
  // Crowded belts: boxes of slanted bits hold corners of their neighbours.
  sim::ConveyorCameraOptions o;
  o.min_gap_mm = 1.0;
  int checked = 0, right = 0;
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    const auto img = sim::renderConveyorImage(seed, 16, o);
    for (const auto& t : img.bits) {
      const auto r = orientBit(img.bgr, t.box_px);
      ++checked;
      right += r.found && gap(r.angle_deg, t.angle_deg, 180) < 3 && gap(r.heading_deg, t.heading_deg, 360) < 10;
    }
  }
  EXPECT_GE(checked, 60);
  EXPECT_GE(right, checked * 9 / 10) << right << " of " << checked;
}

TEST(BitOrientation, ABitAlongTheImageAxesHasItsAngleInRange) {
  // A bit lying along x: its second moments leave a residue just below 0 deg, which must not
  // come out as 180 or 360.
  for (double heading : {0.0, 180.0, 90.0, 270.0}) {
    sim::ConveyorCameraOptions o;
    o.fixed_class = 9;
    o.fixed_heading_deg = heading;
    o.noise_sigma = 0;
    const auto img = sim::renderConveyorImage(5, 1, o);
    ASSERT_EQ(img.bits.size(), 1u);
    const auto r = orientBit(img.bgr, img.bits[0].box_px);
    ASSERT_TRUE(r.found) << r.why_not;
    EXPECT_GE(r.angle_deg, 0);
    EXPECT_LT(r.angle_deg, 180);
    EXPECT_FALSE(std::signbit(r.angle_deg));
    EXPECT_LT(r.heading_deg, 360);
    EXPECT_LT(gap(r.heading_deg, heading, 360), 2);
  }
}

TEST(BitOrientation, NothingToOrientIsSaidSo) {
  const cv::Mat belt(100, 100, CV_8UC3, cv::Scalar(60, 60, 60));
  const auto r = orientBit(belt, cv::Rect(10, 10, 50, 50));
  EXPECT_FALSE(r.found);
  EXPECT_EQ(r.why_not, "no edges in the box");
  // The textured belt alone, with its grain and weave: no bit in it.
  const auto empty = sim::renderConveyorImage(3, 0, sim::ConveyorCameraOptions{});
  for (const cv::Rect box : {cv::Rect(100, 100, 80, 80), cv::Rect(300, 200, 120, 40), cv::Rect(0, 0, 60, 200)}) {
    const auto e = orientBit(empty.bgr, box);
    EXPECT_FALSE(e.found) << "found a bit of " << e.length_px << " x " << e.width_px << " px in the belt at " << box;
  }
  EXPECT_EQ(orientBit(cv::Mat(50, 50, CV_16U, cv::Scalar(0)), cv::Rect(0, 0, 10, 10)).why_not,
            "the image is not 8-bit grey or BGR");
  EXPECT_FALSE(orientBit(belt, cv::Rect(200, 200, 10, 10)).found);
  EXPECT_EQ(orientBit(belt, cv::Rect(200, 200, 10, 10)).why_not, "the box is outside the image");
  EXPECT_EQ(orientBit(cv::Mat(), cv::Rect(0, 0, 10, 10)).why_not, "empty image or box");
}

}  // namespace
}  // namespace picker::conveyor
