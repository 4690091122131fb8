// Gripper backend `dio`: a pneumatic gripper on valve outputs and a part-present input.
#include "io/gripper/dio_gripper.hpp"

#include <gtest/gtest.h>

#include "sim/sim_devices.hpp"

namespace picker {
namespace {

struct DioRig {
  ManualClock clock;
  DioConfig dio_config;
  GripperConfig g;
  std::unique_ptr<sim::SimDigitalIo> dio;
  std::unique_ptr<DioGripper> gripper;
  explicit DioRig(bool double_solenoid) {
    dio_config.outputs = {{"valve_close", 4}};
    if (double_solenoid) dio_config.outputs["valve_open"] = 5;
    dio_config.inputs = {{"part_present", 7}};
    g.backend = GripperBackend::kDio;
    g.close_time_ms = 250;
    dio = std::make_unique<sim::SimDigitalIo>(dio_config);
    EXPECT_TRUE(dio->connect());
    gripper = std::make_unique<DioGripper>(g, dio_config, *dio, clock);
  }
};

TEST(DioGripper, ClosesTheValveAndHoldsWhenAPartIsPresent) {
  DioRig rig(true);
  ASSERT_TRUE(rig.gripper->connect());
  EXPECT_EQ(rig.gripper->status().state, GripperState::kUnknown) << "no position sensing before a command";
  ASSERT_TRUE(rig.gripper->close());
  EXPECT_TRUE(rig.dio->output(4));
  EXPECT_FALSE(rig.dio->output(5));
  EXPECT_EQ(rig.gripper->status().state, GripperState::kMoving);
  rig.clock.advance(fromMs(249));
  EXPECT_EQ(rig.gripper->status().state, GripperState::kMoving);
  rig.clock.advance(fromMs(2));
  EXPECT_EQ(rig.gripper->status().state, GripperState::kClosedEmpty);
  rig.dio->setInput(7, true);
  EXPECT_EQ(rig.gripper->status().state, GripperState::kHolding);
  ASSERT_TRUE(rig.gripper->open());
  EXPECT_FALSE(rig.dio->output(4));
  EXPECT_TRUE(rig.dio->output(5));
  rig.clock.advance(fromMs(300));
  EXPECT_EQ(rig.gripper->status().state, GripperState::kOpen);
}

TEST(DioGripper, ASingleSolenoidOpensByDroppingTheCloseValve) {
  DioRig rig(false);
  ASSERT_TRUE(rig.gripper->connect());
  ASSERT_TRUE(rig.gripper->close());
  EXPECT_TRUE(rig.dio->output(4));
  ASSERT_TRUE(rig.gripper->open());
  EXPECT_FALSE(rig.dio->output(4));
}

TEST(DioGripper, LostWithTheDigitalIo) {
  DioRig rig(true);
  ASSERT_TRUE(rig.gripper->connect());
  rig.dio->disconnect();
  EXPECT_FALSE(rig.gripper->status().connected);
  EXPECT_FALSE(rig.gripper->close());
}

TEST(DioGripper, RefusesToConnectUnwired) {
  ManualClock clock;
  DioConfig d;
  sim::SimDigitalIo dio(d);
  ASSERT_TRUE(dio.connect());
  DioGripper g(GripperConfig{}, d, dio, clock);
  auto s = g.connect();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("valve_close and dio.inputs.part_present must be wired"), std::string::npos);
}

}  // namespace
}  // namespace picker
