// Robot backend `dds` against the robot link server over the simulated robot, in one process on a
// domain of its own (Cyclone DDS delivers within the process as it would between processes).
#include "motion/dds_robot.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <thread>

#include "io/dds/dds_link.hpp"
#include "motion/robot_link_server.hpp"
#include "sim/sim_devices.hpp"

namespace picker {
namespace {

int testDomain() { return 100 + static_cast<int>(::getpid() % 100); }

RobotConfig robotConfig() {
  RobotConfig r;
  r.backend = "dds";
  r.max_speed_mm_s = 2000;
  r.max_accel_mm_s2 = 8000;
  r.home = poseFromXyzRpyDeg({300, 0, 500}, {180, 0, 0});
  r.dds.domain_id = testDomain();
  r.dds.ns = "picker_test_" + std::to_string(::getpid());
  r.dds.deadline_ms = 200;
  r.dds.connect_timeout_ms = 3000;
  return r;
}

struct Link {
  RobotConfig config = robotConfig();
  ScaledClock clock{4.0};
  sim::SimRobot robot{config, clock};
  std::unique_ptr<RobotLinkServer> server;
  explicit Link(double offered_deadline_ms = 200) {
    RobotLinkServerOptions o;
    o.domain_id = config.dds.domain_id;
    o.ns = config.dds.ns;
    o.period_ms = 10;
    o.deadline_ms = offered_deadline_ms;
    server = std::make_unique<RobotLinkServer>(o, robot);
    EXPECT_TRUE(server->start());
  }
};

bool waitIdle(DdsRobot& r, double ms = 5000) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double, std::milli>(ms);
  // A request takes a period or two to show as moving; then wait for the end.
  while (std::chrono::steady_clock::now() < until) {
    const auto s = r.status();
    if (!s.connected || !s.fault.empty()) return false;
    if (!s.moving) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

TEST(DdsRobot, TopicsCarryTheRos2PrefixAndTypeNames) {
  const auto t = robotLinkTopics("picker");
  EXPECT_EQ(t.motion_request, "rt/picker/motion_request");
  EXPECT_EQ(t.robot_state, "rt/picker/robot_state");
  EXPECT_STREQ(picker_msgs_msg_dds__RobotState__desc.m_typename, "picker_msgs::msg::dds_::RobotState_");
  EXPECT_STREQ(picker_msgs_msg_dds__MotionRequest__desc.m_typename, "picker_msgs::msg::dds_::MotionRequest_");
  EXPECT_STREQ(geometry_msgs_msg_dds__PoseStamped__desc.m_typename, "geometry_msgs::msg::dds_::PoseStamped_");
}

TEST(DdsRobot, PosesTravelInMetresAndComeBackInMillimetres) {
  const Pose p = poseFromXyzRpyDeg({412.5, -33.25, 180.0}, {180, 10, -35});
  const auto m = dds::toMsg(p);
  EXPECT_DOUBLE_EQ(m.position.x, 0.4125);
  EXPECT_DOUBLE_EQ(m.position.z, 0.18);
  const Pose back = dds::fromMsg(m);
  EXPECT_LT((back.translation() - p.translation()).norm(), 1e-9);
  EXPECT_LT((back.linear() - p.linear()).norm(), 1e-9);
}

TEST(DdsRobot, MovesTheRobotThroughTheLink) {
  Link link;
  DdsRobot robot(link.config);
  ASSERT_TRUE(robot.connect());
  auto s = robot.status();
  EXPECT_TRUE(s.connected);
  EXPECT_LT((s.base_T_tcp.translation() - link.config.home.translation()).norm(), 0.01);
  const Pose target = poseFromXyzRpyDeg({500, 100, 300}, {180, 0, 30});
  ASSERT_TRUE(robot.moveTo(target, 1.0));
  EXPECT_TRUE(robot.status().moving) << "moving from the moment the request is sent";
  ASSERT_TRUE(waitIdle(robot));
  s = robot.status();
  EXPECT_LT((s.base_T_tcp.translation() - target.translation()).norm(), 0.01);
  EXPECT_LT(Eigen::AngleAxisd(s.base_T_tcp.linear().transpose() * target.linear()).angle(), 1e-4);
}

TEST(DdsRobot, AWaypointSequenceEndsAtTheLastWaypoint) {
  Link link;
  DdsRobot robot(link.config);
  ASSERT_TRUE(robot.connect());
  const std::vector<Pose> path = {poseFromXyzRpyDeg({400, 0, 450}, {180, 0, 0}),
                                  poseFromXyzRpyDeg({450, 80, 400}, {180, 0, 0}),
                                  poseFromXyzRpyDeg({500, -60, 350}, {180, 0, 90})};
  ASSERT_TRUE(robot.moveThrough(path, 1.0));
  ASSERT_TRUE(waitIdle(robot));
  EXPECT_LT((robot.status().base_T_tcp.translation() - path.back().translation()).norm(), 0.01);
  ASSERT_TRUE(robot.setTool(true));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_TRUE(robot.toolClosed());
}

TEST(DdsRobot, StopHaltsAMove) {
  Link link;
  DdsRobot robot(link.config);
  ASSERT_TRUE(robot.connect());
  const Pose far = poseFromXyzRpyDeg({900, 300, 300}, {180, 0, 0});
  ASSERT_TRUE(robot.moveTo(far, 0.05));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  robot.stop();
  ASSERT_TRUE(waitIdle(robot, 1000));
  EXPECT_GT((robot.status().base_T_tcp.translation() - far.translation()).norm(), 100.0);
}

TEST(DdsRobot, ARobotFaultComesBackAndIsCleared) {
  Link link;
  // The simulated robot's own fault injection: its third move and every later one fail.
  link.config.fault.fail_after_ops = 3;
  sim::SimRobot faulty(link.config, link.clock);
  link.server->stop();
  RobotLinkServerOptions o;
  o.domain_id = link.config.dds.domain_id;
  o.ns = link.config.dds.ns + "_f";
  o.period_ms = 10;
  o.deadline_ms = 200;
  RobotLinkServer server(o, faulty);
  ASSERT_TRUE(server.start());
  RobotConfig c = link.config;
  c.dds.ns = o.ns;
  DdsRobot robot(c);
  ASSERT_TRUE(robot.connect());
  ASSERT_TRUE(robot.moveTo(poseFromXyzRpyDeg({350, 0, 450}, {180, 0, 0}), 1.0));
  ASSERT_TRUE(waitIdle(robot));
  ASSERT_TRUE(robot.moveTo(poseFromXyzRpyDeg({400, 0, 450}, {180, 0, 0}), 1.0));
  ASSERT_TRUE(waitIdle(robot));
  ASSERT_TRUE(robot.moveTo(poseFromXyzRpyDeg({450, 0, 450}, {180, 0, 0}), 1.0));
  RobotStatus s;
  for (int i = 0; i < 200 && s.fault.empty(); ++i) {
    s = robot.status();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_TRUE(s.connected) << "a fault is not a loss";
  EXPECT_NE(s.fault.find("fault injection"), std::string::npos) << s.fault;
  EXPECT_FALSE(robot.moveTo(link.config.home, 1.0)) << "no moves in fault";
  ASSERT_TRUE(robot.clearFault());
  EXPECT_TRUE(robot.status().fault.empty());
}

TEST(DdsRobot, ASilentRobotIsLostWithinItsDeadline) {
  Link link;
  DdsRobot robot(link.config);
  ASSERT_TRUE(robot.connect());
  ASSERT_TRUE(robot.status().connected);
  link.server->setSilent(true);
  const auto t0 = std::chrono::steady_clock::now();
  RobotStatus s;
  do {
    s = robot.status();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  } while (s.connected && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(3));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_FALSE(s.connected);
  EXPECT_LT(ms, 200 + 150) << "deadline 200 ms";
  EXPECT_NE(s.fault.find("within its 200 ms deadline"), std::string::npos) << s.fault;
  EXPECT_FALSE(robot.moveTo(link.config.home, 1.0));
  EXPECT_FALSE(robot.clearFault()) << "Clear while the robot is still silent";
  link.server->setSilent(false);
  ASSERT_TRUE(robot.clearFault()) << "Clear finds the robot again once it is back";
  EXPECT_TRUE(robot.status().connected);
}

TEST(DdsRobot, NoRobotNamesTheTopicAndDomain) {
  RobotConfig c = robotConfig();
  c.dds.ns = "nobody_here";
  c.dds.connect_timeout_ms = 300;
  DdsRobot robot(c);
  auto s = robot.connect();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("no robot state on rt/nobody_here/robot_state (domain " +
                                   std::to_string(c.dds.domain_id) + ") within 300 ms"),
            std::string::npos)
      << s.error().message;
}

TEST(DdsRobot, AWriterOfferingTooLongADeadlineIsNamed) {
  Link link(1000);  // offers 1000 ms; the station requests 200 ms
  RobotConfig c = link.config;
  c.dds.connect_timeout_ms = 500;
  DdsRobot robot(c);
  auto s = robot.connect();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("deadline; it must offer at most 200 ms"), std::string::npos) << s.error().message;
}

}  // namespace
}  // namespace picker
