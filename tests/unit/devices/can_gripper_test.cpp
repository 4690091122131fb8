// Gripper backend `can` against the simulated CANopen node over the in-process bus, and over
// SocketCAN (vcan0) where this kernel has AF_CAN.
#include "io/gripper/canopen_gripper.hpp"

#include <gtest/gtest.h>

#include <thread>

#include "io/gripper/canopen_protocol.hpp"
#include "sim/can_gripper_sim.hpp"

namespace picker {
namespace {

GripperConfig config() {
  GripperConfig g;
  g.backend = GripperBackend::kCan;
  g.stroke_mm = 140;
  g.close_time_ms = 150;
  g.can.node_id = 12;
  g.can.heartbeat_timeout_ms = 200;
  g.can.sdo_timeout_ms = 100;
  return g;
}

bool waitState(Gripper& g, GripperState s, double ms = 2000) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double, std::milli>(ms);
  while (std::chrono::steady_clock::now() < until) {
    if (g.status().state == s) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return false;
}

struct Rig {
  std::unique_ptr<sim::CanGripperSim> node;
  std::unique_ptr<CanopenGripper> gripper;
  explicit Rig(double part_width_mm, GripperConfig g = config()) {
    auto pipe = makeCanPipe("test bus");
    EXPECT_TRUE(pipe);
    g.can.sim_part_width_mm = part_width_mm;
    node = std::make_unique<sim::CanGripperSim>(sim::canGripperSimOptions(g), std::move(pipe->second));
    node->start();
    gripper = std::make_unique<CanopenGripper>(g, std::move(pipe->first));
  }
};

TEST(CanGripper, StartsTheNodeAndGripsAPart) {
  Rig rig(60);
  ASSERT_TRUE(rig.gripper->connect());
  EXPECT_EQ(rig.node->nmtState(), canopen::kStateOperational);
  auto s = rig.gripper->status();
  EXPECT_TRUE(s.connected);
  EXPECT_TRUE(s.fault.empty()) << s.fault;
  ASSERT_TRUE(waitState(*rig.gripper, GripperState::kOpen)) << "fully open after start";
  ASSERT_TRUE(rig.gripper->close());
  EXPECT_EQ(rig.gripper->status().state, GripperState::kMoving) << "moving as soon as the command is acknowledged";
  ASSERT_TRUE(waitState(*rig.gripper, GripperState::kHolding));
  EXPECT_NEAR(rig.gripper->positionMm(), 60.0, 0.11) << "stopped on the part";
  ASSERT_TRUE(rig.gripper->open());
  ASSERT_TRUE(waitState(*rig.gripper, GripperState::kOpen));
  EXPECT_NEAR(rig.gripper->positionMm(), 140.0, 0.11);
}

TEST(CanGripper, ClosingOnNothingIsClosedEmpty) {
  Rig rig(0);
  ASSERT_TRUE(rig.gripper->connect());
  ASSERT_TRUE(rig.gripper->close());
  ASSERT_TRUE(waitState(*rig.gripper, GripperState::kClosedEmpty));
  EXPECT_NEAR(rig.gripper->positionMm(), 0.0, 0.11);
}

TEST(CanGripper, ASilentNodeIsLostWithinTheHeartbeatTimeout) {
  Rig rig(60);
  ASSERT_TRUE(rig.gripper->connect());
  ASSERT_TRUE(rig.gripper->status().connected);
  rig.node->setSilent(true);
  const auto t0 = std::chrono::steady_clock::now();
  GripperStatus s;
  do {
    s = rig.gripper->status();
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  } while (s.connected && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(2));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_FALSE(s.connected);
  EXPECT_LT(ms, 200 + 100) << "heartbeat timeout 200 ms";
  EXPECT_NE(s.fault.find("no heartbeat from node 12"), std::string::npos) << s.fault;
  auto c = rig.gripper->close();
  EXPECT_FALSE(c);
}

TEST(CanGripper, ConnectWithoutANodeTimesOutNamingIt) {
  Rig rig(60);
  rig.node->setSilent(true);
  auto s = rig.gripper->connect();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("node 12 sent no boot-up after NMT reset within 200 ms"), std::string::npos)
      << s.error().message;
}

TEST(CanGripper, BusOffIsAFault) {
  Rig rig(60);
  ASSERT_TRUE(rig.gripper->connect());
  rig.node->sendBusOff();
  ASSERT_TRUE(waitState(*rig.gripper, GripperState::kFault));
  EXPECT_NE(rig.gripper->status().fault.find("CAN bus-off"), std::string::npos);
  EXPECT_FALSE(rig.gripper->close()) << "no commands in fault";
  ASSERT_TRUE(rig.gripper->connect()) << "connect (Reset) starts the node again";
  EXPECT_TRUE(rig.gripper->status().fault.empty());
}

TEST(CanGripper, TheNodesErrorCodeIsReported) {
  Rig rig(60);
  ASSERT_TRUE(rig.gripper->connect());
  rig.node->setError(0x42);
  ASSERT_TRUE(waitState(*rig.gripper, GripperState::kFault));
  EXPECT_NE(rig.gripper->status().fault.find("reports error 0x42"), std::string::npos) << rig.gripper->status().fault;
}

TEST(CanGripper, ARefusedSdoWriteGivesTheAbortCode) {
  // The node was built for a 140 mm stroke; a station configured wider is refused at connect.
  GripperConfig wider = config();
  wider.stroke_mm = 200;
  auto pipe = makeCanPipe("bus 2");
  ASSERT_TRUE(pipe);
  sim::CanGripperSimOptions o;
  o.node_id = 12;
  o.stroke_mm = 140;
  sim::CanGripperSim node(o, std::move(pipe->second));
  node.start();
  CanopenGripper gripper(wider, std::move(pipe->first));
  auto s = gripper.connect();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("refused the write of 0x2103:0 (SDO abort 0x06090030)"), std::string::npos)
      << s.error().message;
}

TEST(CanGripper, TheOtherEndClosingIsLost) {
  Rig rig(60);
  ASSERT_TRUE(rig.gripper->connect());
  rig.node.reset();  // the simulated node and its end of the bus go away
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_FALSE(rig.gripper->status().connected);
}

TEST(CanGripper, OverSocketCan) {
  if (auto s = socketCanAvailable(); !s)
    GTEST_SKIP() << "this kernel has no SocketCAN (" << s.error().message << ")";
  auto station_end = openSocketCan("vcan0");
  auto node_end = openSocketCan("vcan0");
  if (!station_end || !node_end)
    GTEST_SKIP() << "no vcan0 interface (ip link add dev vcan0 type vcan && ip link set up vcan0): "
                 << (station_end ? node_end.error().message : station_end.error().message);
  sim::CanGripperSimOptions o;
  o.node_id = 12;
  o.full_stroke_time_ms = 150;
  sim::CanGripperSim node(o, std::move(node_end.value()));
  node.start();
  CanopenGripper gripper(config(), std::move(station_end.value()));
  ASSERT_TRUE(gripper.connect());
  ASSERT_TRUE(gripper.close());
  EXPECT_TRUE(waitState(gripper, GripperState::kHolding));
}

}  // namespace
}  // namespace picker
