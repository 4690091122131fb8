// Robot backend `dds` against the robot link server over the simulated robot, in one process on a
// domain of its own (Cyclone DDS delivers within the process as it would between processes).
#include "motion/dds_robot.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <limits>
#include <thread>

#include "io/dds/dds_link.hpp"
#include "motion/robot_link_messages.hpp"
#include "motion/robot_link_server.hpp"
#include "sim/sim_devices.hpp"

namespace picker {
namespace {

int testDomain() { return 100 + static_cast<int>(::getpid() % 100); }

RobotConfig robotConfig() {
  RobotConfig r;
  r.backend = RobotBackend::kDds;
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

// The whole path goes in one request, blended by the robot's end; the station hears the points
// passed on the way and the end.
TEST(DdsRobot, ABlendedPathIsFollowedToItsLastWaypointAndItsProgressComesBack) {
  Link link;
  DdsRobot robot(link.config);
  ASSERT_TRUE(robot.connect());
  motion::Path path{{{poseFromXyzRpyDeg({400, 0, 450}, {180, 0, 0}), 1.0},
                     {poseFromXyzRpyDeg({450, 80, 400}, {180, 0, 0}), 0.8},
                     {poseFromXyzRpyDeg({500, -60, 350}, {180, 0, 90}), 0.3}},
                    40.0};
  ASSERT_TRUE(robot.moveAlong(path));
  EXPECT_EQ(robot.status().waypoints_passed, 0u) << "nothing of this request passed before the robot says so";
  size_t most = 0;
  bool saw_partial = false;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (robot.status().moving && std::chrono::steady_clock::now() < until) {
    const size_t passed = robot.status().waypoints_passed;
    EXPECT_GE(passed, most) << "points passed never go back";
    most = std::max(most, passed);
    saw_partial = saw_partial || (passed > 0 && passed < 3);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_FALSE(robot.status().moving);
  EXPECT_TRUE(saw_partial) << "the link reports the points passed while the path is under way";
  EXPECT_EQ(robot.status().waypoints_passed, 3u);
  EXPECT_LT((robot.status().base_T_tcp.translation() - path.points.back().pose.translation()).norm(), 0.01);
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

geometry_msgs_msg_dds__Pose_ rosPose(double x, double y, double z, double qx, double qy, double qz, double qw) {
  geometry_msgs_msg_dds__Pose_ m{};
  m.position = {x, y, z};
  m.orientation = {qx, qy, qz, qw};
  return m;
}

picker_msgs_msg_dds__MotionRequest_ moveRequest(geometry_msgs_msg_dds__Pose_* poses, uint32_t n, double speed) {
  picker_msgs_msg_dds__MotionRequest_ m{};
  m.header.frame_id = const_cast<char*>("base");
  m.id = 41;
  m.kind = 0;
  m.waypoints._buffer = poses;
  m.waypoints._length = m.waypoints._maximum = n;
  m.speed_fraction = speed;
  return m;
}

TEST(RobotLinkMessages, AMoveIsDecodedInMillimetresWithItsSpeed) {
  geometry_msgs_msg_dds__Pose_ poses[2] = {rosPose(0.4, -0.1, 0.3, 1, 0, 0, 0), rosPose(0.5, 0, 0.25, 0, 0, 0, 1)};
  auto r = decodeMotionRequest(moveRequest(poses, 2, 0.5));
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(r->id, 41u);
  EXPECT_EQ(r->kind, LinkRequestKind::kMove);
  ASSERT_EQ(r->path.points.size(), 2u);
  EXPECT_LT((r->path.points[0].pose.translation() - Eigen::Vector3d(400, -100, 300)).norm(), 1e-9);
  EXPECT_NEAR(r->path.points[0].pose.linear()(1, 1), -1.0, 1e-12) << "180 deg about x";
  EXPECT_DOUBLE_EQ(r->path.points[0].speed_fraction, 0.5);
  EXPECT_DOUBLE_EQ(r->path.points[1].speed_fraction, 0.5) << "no per-waypoint speeds: speed_fraction for all";
  EXPECT_DOUBLE_EQ(r->path.blend_mm, 0.0);
}

TEST(RobotLinkMessages, PerWaypointSpeedsAndTheBlendAreDecodedAndChecked) {
  geometry_msgs_msg_dds__Pose_ poses[2] = {rosPose(0.4, -0.1, 0.3, 1, 0, 0, 0), rosPose(0.5, 0, 0.25, 1, 0, 0, 0)};
  double speeds[2] = {1.0, 0.3};
  auto m = moveRequest(poses, 2, 1.0);
  m.speed_fractions = {2, 2, speeds, false};
  m.blend_mm = 50;
  auto r = decodeMotionRequest(m);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_DOUBLE_EQ(r->path.points[1].speed_fraction, 0.3);
  EXPECT_DOUBLE_EQ(r->path.blend_mm, 50.0);
  EXPECT_FALSE(r->path.contact);
  m.contact = true;
  EXPECT_TRUE(decodeMotionRequest(m)->path.contact);
  speeds[1] = 0;
  ASSERT_FALSE(decodeMotionRequest(m));
  EXPECT_NE(decodeMotionRequest(m).error().message.find("speed_fractions[1] 0.000000 is not in (0, 1]"), std::string::npos);
  speeds[1] = 0.3;
  m.speed_fractions._length = 1;
  ASSERT_FALSE(decodeMotionRequest(m));
  EXPECT_NE(decodeMotionRequest(m).error().message.find("1 speed_fractions for 2 waypoints"), std::string::npos);
  m.speed_fractions._length = 2;
  for (const double bad : {-1.0, 501.0, std::numeric_limits<double>::quiet_NaN()}) {
    m.blend_mm = bad;
    auto b = decodeMotionRequest(m);
    ASSERT_FALSE(b) << bad;
    EXPECT_NE(b.error().message.find("blend_mm"), std::string::npos) << b.error().message;
  }
}

TEST(RobotLinkMessages, WhatNoRobotShouldActOnIsRefusedWithTheFieldNamed) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    geometry_msgs_msg_dds__Pose_ pose;
    uint32_t n;
    double speed;
    std::string says;
  };
  const std::vector<Case> cases = {
      {rosPose(0.4, 0, 0.3, 0, 0, 0, 1), 0, 0.5, "a move names no waypoint"},
      {rosPose(nan, 0, 0.3, 0, 0, 0, 1), 1, 0.5, "waypoint 0: position is not finite"},
      {rosPose(0.4, 0, inf, 0, 0, 0, 1), 1, 0.5, "waypoint 0: position is not finite"},
      {rosPose(1e6, 0, 0.3, 0, 0, 0, 1), 1, 0.5, "m from the base"},
      {rosPose(0.4, 0, 0.3, 0, 0, 0, 0), 1, 0.5, "not a unit quaternion (norm 0.000000)"},
      {rosPose(0.4, 0, 0.3, 0, 0, 0, 2), 1, 0.5, "not a unit quaternion"},
      {rosPose(0.4, 0, 0.3, 0, nan, 0, 1), 1, 0.5, "orientation is not finite"},
      {rosPose(0.4, 0, 0.3, 0, 0, 0, 1), 1, 0.0, "speed_fraction 0.000000 is not in (0, 1]"},
      {rosPose(0.4, 0, 0.3, 0, 0, 0, 1), 1, 1.5, "is not in (0, 1]"},
      {rosPose(0.4, 0, 0.3, 0, 0, 0, 1), 1, nan, "is not in (0, 1]"},
  };
  for (const auto& c : cases) {
    auto pose = c.pose;
    auto r = decodeMotionRequest(moveRequest(&pose, c.n, c.speed));
    ASSERT_FALSE(r) << c.says;
    EXPECT_NE(r.error().message.find("motion request 41: "), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find(c.says), std::string::npos) << r.error().message;
  }
  std::vector<geometry_msgs_msg_dds__Pose_> many(kMaxLinkWaypoints + 1, rosPose(0.4, 0, 0.3, 0, 0, 0, 1));
  EXPECT_FALSE(decodeMotionRequest(moveRequest(many.data(), static_cast<uint32_t>(many.size()), 0.5)));
  auto unknown = moveRequest(nullptr, 0, 1.0);
  unknown.kind = 9;
  auto u = decodeMotionRequest(unknown);
  ASSERT_FALSE(u);
  EXPECT_NE(u.error().message.find("unknown kind 9"), std::string::npos);
  auto stop = moveRequest(nullptr, 0, 0.0);
  stop.kind = 1;
  EXPECT_TRUE(decodeMotionRequest(stop)) << "a stop needs no waypoint and no speed";
}

TEST(RobotLinkMessages, ARobotStateWithANanPoseOrAnUnknownStatusIsRefused) {
  picker_msgs_msg_dds__RobotState_ s{};
  s.tcp.pose = rosPose(0.3, 0, 0.5, 1, 0, 0, 0);
  s.motion_status = 2;
  s.fault = const_cast<char*>("");
  ASSERT_TRUE(decodeRobotState(s));
  s.motion_status = 5;
  auto bad = decodeRobotState(s);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("unknown motion_status 5"), std::string::npos);
  s.motion_status = 1;
  s.tcp.pose.position.y = std::numeric_limits<double>::quiet_NaN();
  bad = decodeRobotState(s);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("robot state: tcp: position is not finite"), std::string::npos);
}

// A raw writer on one of the link's topics, as a misbehaving peer on the network would have.
struct Peer {
  dds::Entity participant, writer;
  // The station's state reader requests a deadline: a writer must offer one to be matched.
  Peer(const RobotConfig& c, const dds_topic_descriptor_t* type, const std::string& topic) {
    participant = std::move(dds::createParticipant(c.dds.domain_id, "peer").value());
    writer = std::move(
        dds::createWriter(participant, type, topic, {.reliable = true, .depth = 16, .deadline_ms = c.dds.deadline_ms / 2})
            .value());
  }
};

TEST(DdsRobot, AMalformedRobotStateFaultsTheRobotUntilClearFault) {
  Link link;
  DdsRobot robot(link.config);
  ASSERT_TRUE(robot.connect());
  Peer peer(link.config, &picker_msgs_msg_dds__RobotState__desc, robotLinkTopics(link.config.dds.ns).robot_state);
  link.server->setSilent(true);  // so that the peer's state is the last one
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  picker_msgs_msg_dds__RobotState_ s{};
  s.header.frame_id = const_cast<char*>("base");
  s.tcp.header = s.header;
  s.tcp.pose = rosPose(std::numeric_limits<double>::quiet_NaN(), 0, 0.5, 1, 0, 0, 0);
  s.fault = const_cast<char*>("");
  ASSERT_TRUE(dds::write(peer.writer, &s, "robot_state"));
  RobotStatus st;
  for (int i = 0; i < 40 && st.fault.empty(); ++i) {
    st = robot.status();
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  EXPECT_TRUE(st.connected);
  EXPECT_NE(st.fault.find("robot (dds): malformed robot state: tcp: position is not finite"), std::string::npos)
      << st.fault;
  EXPECT_TRUE(st.base_T_tcp.matrix().allFinite()) << "the last good pose stands";
  EXPECT_FALSE(robot.moveTo(link.config.home, 1.0)) << "no moves on a state it cannot trust";
  link.server->setSilent(false);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  EXPECT_FALSE(robot.status().fault.empty()) << "good states after a bad one do not clear the fault";
  ASSERT_TRUE(robot.clearFault());
  EXPECT_TRUE(robot.status().fault.empty());
}

TEST(RobotLinkServer, AMoveWithNoWaypointOrANanTargetIsRefusedAndTheRobotStaysPut) {
  Link link;
  DdsRobot robot(link.config);
  ASSERT_TRUE(robot.connect());
  const Pose before = robot.status().base_T_tcp;
  Peer peer(link.config, &picker_msgs_msg_dds__MotionRequest__desc, robotLinkTopics(link.config.dds.ns).motion_request);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));  // matched
  const uint64_t handled = link.server->requestsHandled();
  auto none = moveRequest(nullptr, 0, 0.5);
  ASSERT_TRUE(dds::write(peer.writer, &none, "motion_request"));
  RobotStatus st;
  for (int i = 0; i < 200 && st.fault.empty(); ++i) {
    st = robot.status();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_NE(st.fault.find("motion request 41: a move names no waypoint"), std::string::npos) << st.fault;
  ASSERT_TRUE(robot.clearFault());
  auto nan_pose = rosPose(std::numeric_limits<double>::quiet_NaN(), 0, 0.3, 0, 0, 0, 1);
  auto bad = moveRequest(&nan_pose, 1, 0.5);
  ASSERT_TRUE(dds::write(peer.writer, &bad, "motion_request"));
  st = {};
  for (int i = 0; i < 200 && st.fault.empty(); ++i) {
    st = robot.status();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_NE(st.fault.find("waypoint 0: position is not finite"), std::string::npos) << st.fault;
  EXPECT_GE(link.server->requestsHandled(), handled + 2);
  EXPECT_LT((robot.status().base_T_tcp.translation() - before.translation()).norm(), 1e-6) << "the robot never moved";
}

}  // namespace
}  // namespace picker
