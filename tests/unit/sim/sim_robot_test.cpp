#include <gtest/gtest.h>

#include "sim/sim_devices.hpp"

namespace picker::sim {
namespace {

TEST(SimRobot, TrapezoidDurationMatchesTheProfile) {
  const Pose a = poseFromXyzRpyDeg({0, 0, 0}, {180, 0, 0});
  // 1000 mm at 1000 mm/s, 2000 mm/s^2: 0.5 s up, 0.5 s down covering 500 mm, 0.5 s cruise.
  EXPECT_NEAR(SimRobot::moveDurationS(a, poseFromXyzRpyDeg({1000, 0, 0}, {180, 0, 0}), 1000, 2000), 1.5, 1e-9);
  // 100 mm: triangle, 2 * sqrt(100 / 2000).
  EXPECT_NEAR(SimRobot::moveDurationS(a, poseFromXyzRpyDeg({0, 100, 0}, {180, 0, 0}), 1000, 2000),
              2 * std::sqrt(0.05), 1e-9);
}

TEST(SimRobot, MovesAndReportsDoneOnTheStationClock) {
  ManualClock clock;
  RobotConfig rc;
  rc.home = poseFromXyzRpyDeg({0, 0, 500}, {180, 0, 0});
  SimRobot robot(rc, clock);
  EXPECT_FALSE(robot.moveTo(rc.home, 1.0));  // not connected
  ASSERT_TRUE(robot.connect());
  const Pose target = poseFromXyzRpyDeg({1000, 0, 500}, {180, 0, 0});
  ASSERT_TRUE(robot.moveTo(target, 1.0));
  EXPECT_TRUE(robot.status().moving);
  clock.advance(std::chrono::milliseconds(750));  // halfway in time: halfway in distance
  EXPECT_NEAR(robot.status().base_T_tcp.translation().x(), 500, 1e-6);
  clock.advance(std::chrono::milliseconds(760));
  EXPECT_FALSE(robot.status().moving);
  EXPECT_TRUE(robot.status().base_T_tcp.isApprox(target, 1e-9));
}

TEST(SimRobot, StopHaltsWhereItIs) {
  ManualClock clock;
  RobotConfig rc;
  rc.home = Pose::Identity();  // from the origin: halfway along x is 250 mm
  SimRobot robot(rc, clock);
  ASSERT_TRUE(robot.connect());
  ASSERT_TRUE(robot.moveTo(poseFromXyzRpyDeg({1000, 0, 0}, {0, 0, 0}), 1.0));
  clock.advance(std::chrono::milliseconds(500));
  robot.stop();
  const double x = robot.status().base_T_tcp.translation().x();
  EXPECT_NEAR(x, 250, 1e-6);
  EXPECT_FALSE(robot.status().moving);
  clock.advance(std::chrono::seconds(2));
  EXPECT_NEAR(robot.status().base_T_tcp.translation().x(), x, 1e-9);
}

TEST(SimRobot, FaultInjectionFailsAfterNOperations) {
  ManualClock clock;
  RobotConfig rc;
  rc.fault.fail_after_ops = 2;
  SimRobot robot(rc, clock);
  ASSERT_TRUE(robot.connect());
  EXPECT_TRUE(robot.moveTo(Pose::Identity(), 1.0));
  auto s = robot.moveTo(Pose::Identity(), 1.0);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("fail_after_ops"), std::string::npos);
  EXPECT_FALSE(robot.status().fault.empty());
  RobotConfig rc2;
  rc2.fault.fail_on_connect = true;
  SimRobot r2(rc2, clock);
  EXPECT_FALSE(r2.connect());
}

}  // namespace
}  // namespace picker::sim
