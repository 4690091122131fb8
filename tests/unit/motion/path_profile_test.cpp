#include "motion/path_profile.hpp"

#include <gtest/gtest.h>

#include "motion/move_estimate.hpp"

namespace picker::motion {
namespace {

const Limits kLimits{1000.0, 2000.0};

Pose at(double x, double y, double z, double yaw_deg = 0) { return poseFromXyzRpyDeg({x, y, z}, {180, 0, yaw_deg}); }

Path through(std::initializer_list<PathPoint> points, double blend_mm) { return Path{points, blend_mm}; }

// Time of the path, sampled: the TCP never goes faster than the segment it is on allows, never jumps,
// and the points passed only grow.
struct Walk {
  double max_speed_ratio = 0;
  size_t max_passed = 0;
  bool monotonic = true;
};
Walk walk(const PathProfile& p, const Path& path, const Pose& from) {
  Walk w;
  const double dt = 1e-3;
  Pose prev = from;
  size_t passed = 0;
  for (double t = 0; t <= p.durationS() + 2 * dt; t += dt) {
    const auto s = p.at(t);
    if (s.passed < passed) w.monotonic = false;
    passed = s.passed;
    w.max_passed = std::max(w.max_passed, s.passed);
    const size_t seg = std::min(s.passed, path.points.size() - 1);
    const double limit = kLimits.speed_mm_s * path.points[seg].speed_fraction;
    const double prev_limit = seg > 0 ? kLimits.speed_mm_s * path.points[seg - 1].speed_fraction : limit;
    const double v = travelMm(prev, s.pose) / dt;
    w.max_speed_ratio = std::max(w.max_speed_ratio, v / std::max(limit, prev_limit));
    prev = s.pose;
  }
  return w;
}

TEST(PathProfile, OnePointIsTheTrapezoidOfAMove) {
  const Pose from = at(0, 0, 0);
  for (const double x : {1000.0, 100.0}) {  // cruising, and a triangle
    const PathProfile p(from, Path::to(at(x, 0, 0), 1.0), kLimits);
    EXPECT_NEAR(p.durationS(), profileSeconds(x, 1000, 2000), 1e-9) << x;
    EXPECT_EQ(p.at(0).passed, 0u);
    EXPECT_EQ(p.at(p.durationS()).passed, 1u);
    EXPECT_TRUE(p.at(p.durationS()).pose.isApprox(at(x, 0, 0)));
  }
  // A speed fraction scales speed and acceleration, as a single move always did.
  const PathProfile slow(from, Path::to(at(80, 0, 0), 0.3), kLimits);
  EXPECT_NEAR(slow.durationS(), profileSeconds(80, 300, 600), 1e-9);
}

TEST(PathProfile, WithoutABlendThePathStopsAtEveryPoint) {
  const Pose from = at(0, 0, 0);
  const Path path = through({{at(300, 0, 0), 1.0}, {at(300, 400, 0), 0.5}}, 0.0);
  const PathProfile p(from, path, kLimits);
  EXPECT_NEAR(p.durationS(), profileSeconds(300, 1000, 2000) + profileSeconds(400, 500, 1000), 1e-9);
  EXPECT_EQ(p.speedAtPoint(0), 0.0);
}

TEST(PathProfile, StraightOnThroughABlendedPointIsOneMove) {
  const PathProfile p(at(0, 0, 0), through({{at(400, 0, 0), 1.0}, {at(1000, 0, 0), 1.0}}, 50.0), kLimits);
  EXPECT_NEAR(p.durationS(), profileSeconds(1000, 1000, 2000), 1e-9);
}

TEST(PathProfile, ACornerIsPassedAtTheSpeedOfItsBlendArc) {
  const Pose from = at(0, 0, 0);
  const Path path = through({{at(0, 0, 200), 1.0}, {at(600, 0, 200), 1.0}}, 50.0);  // up, then across
  const PathProfile p(from, path, kLimits);
  // A right angle blended within 50 mm is an arc of radius 50 mm: v = sqrt(a r).
  EXPECT_NEAR(p.speedAtPoint(0), std::sqrt(2000.0 * 50.0), 1e-9);
  const double stopping = profileSeconds(200, 1000, 2000) + profileSeconds(600, 1000, 2000);
  EXPECT_LT(p.durationS(), stopping - 0.1);
  EXPECT_GT(p.durationS(), profileSeconds(800, 1000, 2000));
  const Walk w = walk(p, path, from);
  EXPECT_TRUE(w.monotonic);
  EXPECT_EQ(w.max_passed, 2u);
  EXPECT_LE(w.max_speed_ratio, 1.01);
}

TEST(PathProfile, TheBlendIsNeverMoreThanHalfASegment) {
  // 80 mm down after the corner: a 200 mm blend is cut to 40 mm.
  const PathProfile p(at(0, 0, 300), through({{at(500, 0, 80), 1.0}, {at(500, 0, 0), 1.0}}, 200.0), kLimits);
  const Eigen::Vector3d in = Eigen::Vector3d(500, 0, -220).normalized();
  const double turn = std::acos(in.dot(Eigen::Vector3d(0, 0, -1)));
  EXPECT_NEAR(p.speedAtPoint(0), std::min(1000.0, std::sqrt(2000.0 * 40.0 / std::tan(turn / 2))), 1e-6);
}

TEST(PathProfile, TurningBackStopsAndAPointAfterASlowSegmentIsEnteredSlowly) {
  const PathProfile back(at(0, 0, 0), through({{at(300, 0, 0), 1.0}, {at(0, 0, 0), 1.0}}, 50.0), kLimits);
  EXPECT_EQ(back.speedAtPoint(0), 0.0);
  const Path path = through({{at(600, 0, 80), 1.0}, {at(600, 0, 0), 0.3}}, 50.0);
  const PathProfile slow(at(0, 0, 80), path, kLimits);
  EXPECT_LE(slow.speedAtPoint(0), 300.0 + 1e-9) << "the 30 % segment is entered at 30 % at most";
  EXPECT_LE(walk(slow, path, at(0, 0, 80)).max_speed_ratio, 1.01);
}

TEST(PathProfile, ATurnOfTheToolAloneIsAStop) {
  const PathProfile p(at(0, 0, 0), through({{at(0, 0, 0, 90), 1.0}, {at(300, 0, 0, 90), 1.0}}, 50.0), kLimits);
  EXPECT_EQ(p.speedAtPoint(0), 0.0);
  EXPECT_NEAR(p.durationS(), profileSeconds(kMmPerRad * M_PI / 2, 1000, 2000) + profileSeconds(300, 1000, 2000), 1e-9);
  EXPECT_TRUE(p.at(p.durationS()).pose.isApprox(at(300, 0, 0, 90)));
}

TEST(PathProfile, AtRestIsWhereItWasAndPassesNothing) {
  const PathProfile rest(at(10, 20, 30));
  EXPECT_EQ(rest.durationS(), 0.0);
  EXPECT_EQ(rest.at(5).passed, 0u);
  EXPECT_TRUE(rest.at(5).pose.isApprox(at(10, 20, 30)));
}

}  // namespace
}  // namespace picker::motion
