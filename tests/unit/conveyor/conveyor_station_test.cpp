// The conveyor station as pickerd builds it from firmware_cfg/conveyor.yaml: the supervisor takes
// the simulated belt's bits off it, moving or stopped, and sorts each into its class's slot, tip
// along the slot; the PLC's registers count them; a lost camera or belt stops it with the reason.
// The simulated cell's truth is read here only, after the run.
#include "unit/conveyor/conveyor_station_fixture.hpp"

namespace picker {
namespace {

using test::ConveyorStation;
using packml::Command;
using packml::State;

TEST_F(ConveyorStation, SortsEveryBitOffTheMovingBelt) {
  build();
  pickAll();
  expectAllSorted();
  const Counters& k = sup_->counters();
  EXPECT_EQ(k.parts_placed, cell_->bits().size());
  EXPECT_EQ(k.bits_missed, 0u);
  EXPECT_EQ(k.parts_failed, 0u);
  // The PLC sees the counts per class, the last bit, the belt stopped while suspended.
  const auto r = inputs();
  const WordOrder wo = config_.plc.word_order;
  EXPECT_EQ(plc::decodeU32(&r[plc::ir::kPartsPlaced], wo), cell_->bits().size());
  EXPECT_EQ(plc::decodeU32(&r[plc::ir::kBitsMissed], wo), 0u);
  uint32_t per_class = 0;
  std::vector<int> truth_per_class(16, 0);
  for (const auto& b : cell_->bits()) ++truth_per_class[static_cast<size_t>(b.class_id)];
  for (int c = 0; c < plc::ir::kClassPlacedWords; ++c) {
    per_class += r[plc::ir::kClassPlaced + c];
    EXPECT_EQ(r[plc::ir::kClassPlaced + c], truth_per_class[static_cast<size_t>(c)]) << "class " << c;
  }
  EXPECT_EQ(per_class, cell_->bits().size());
  const int last = r[plc::ir::kLastClass] - 1;
  EXPECT_EQ(last, cell_->placed().back().class_id);
  EXPECT_LT(r[plc::ir::kLastAngle], 18000);
  EXPECT_LT(r[plc::ir::kLastHeading], 36000);
  EXPECT_EQ(r[plc::ir::kBeltSpeed], 0);  // Suspended: the belt stands
}

// The seed's run: 12 bits scattered under the camera, a jaw's room apart.
TEST_F(ConveyorStation, SortsEveryBitOffAStoppedBelt) {
  edit("    speed_mm_s: 100", "    speed_mm_s: 0");
  edit("  part_count: 6", "  part_count: 12");
  build();
  pickAll();
  expectAllSorted();
  EXPECT_EQ(sup_->counters().bits_missed, 0u);
}

TEST_F(ConveyorStation, ABitTheRobotCannotReachInTimeIsCountedMissedAndReported) {
  // Bits closer than the robot's cycle (60 mm of belt, 0.6 s, against 1.7 s) and a short window
  // (its end past the view's, so every bit is confirmed before it goes): some bits go by.
  edit("    window_mm: [-80, 180]", "    window_mm: [-80, 100]");
  edit("    pitch_mm: 200", "    pitch_mm: 60");
  build();
  pickAll();
  const Counters& k = sup_->counters();
  EXPECT_GT(k.bits_missed, 0u);
  EXPECT_EQ(k.parts_placed + k.bits_missed, cell_->bits().size());
  EXPECT_EQ(plc::decodeU32(&inputs()[plc::ir::kBitsMissed], config_.plc.word_order), k.bits_missed);
}

TEST_F(ConveyorStation, BitsOnAStandingBeltTheRobotCannotReachSuspendItWithTheReason) {
  edit("    speed_mm_s: 100", "    speed_mm_s: 0");
  edit("    window_mm: [-80, 180]", "    window_mm: [-80, 0]");
  build();
  sup_->command(Command::kReset);
  ASSERT_TRUE(reach(State::kIdle, 20));
  sup_->command(Command::kStart);
  ASSERT_TRUE(reach(State::kSuspended, 60)) << packml::name(sup_->state());
  EXPECT_EQ(sup_->stopReason(), StopReason::kNoGraspablePart);
  // What it took lay within reach; what is left lies beyond it.
  for (const auto& p : cell_->placed())
    EXPECT_LE((o_T_belt().inverse() * cell_->bitInBase(p.bit, station_->clock->now())).x(), 1.0);
  EXPECT_LT(cell_->placed().size(), cell_->bits().size());
}

TEST_F(ConveyorStation, ALostCameraAbortsWithTheReasonAndStopsTheBelt) {
  edit("    fps: 10", "    fps: 10\n    fault: {disconnect_after_ops: 8}");
  build();
  sup_->command(Command::kReset);
  ASSERT_TRUE(reach(State::kIdle, 20));
  sup_->command(Command::kStart);
  ASSERT_TRUE(reach(State::kAborted, 30)) << packml::name(sup_->state());
  EXPECT_EQ(sup_->stopReason(), StopReason::kCameraLost);
  EXPECT_DOUBLE_EQ(cell_->speed(), 0);
  EXPECT_FALSE(inputs()[0] == 0);
}

TEST_F(ConveyorStation, ALostBeltAbortsWithTheReason) {
  edit("    speed_mm_s: 100", "    speed_mm_s: 100\n    fault: {disconnect_after_ops: 1}");
  build();
  sup_->command(Command::kReset);
  ASSERT_TRUE(reach(State::kIdle, 20));
  sup_->command(Command::kStart);
  ASSERT_TRUE(reach(State::kAborted, 10)) << packml::name(sup_->state());
  EXPECT_EQ(sup_->stopReason(), StopReason::kBeltFault);
}

TEST_F(ConveyorStation, AHeldStationStopsTheBeltAndPicksOnAfterUnhold) {
  build();
  sup_->command(Command::kReset);
  ASSERT_TRUE(reach(State::kIdle, 20));
  sup_->command(Command::kStart);
  ASSERT_TRUE(run([&] { return sup_->counters().parts_placed >= 1; }, 60));
  sup_->command(Command::kHold);
  ASSERT_TRUE(reach(State::kHeld, 10));
  EXPECT_DOUBLE_EQ(cell_->speed(), 0);
  sup_->command(Command::kUnhold);
  ASSERT_TRUE(reach(State::kSuspended, 120)) << packml::name(sup_->state());
  expectAllSorted();
  EXPECT_EQ(sup_->counters().bits_missed, 0u);
}

TEST_F(ConveyorStation, ConfigErrorsNameTheKey) {
  const auto error = [&](const std::string& from, const std::string& to) {
    const std::string saved = text_;
    edit(from, to);
    auto c = loadStation(write());
    std::string e = c.ok() ? "" : c.error().message;
    if (c.ok()) {
      auto s = buildStation(c.value());
      e = s.ok() ? "" : s.error().message;
    }
    text_ = saved;
    return e;
  };
  EXPECT_NE(error("  kind: conveyor", "  kind: bin").find("conveyor"), std::string::npos);
  EXPECT_NE(error("      - {class: PH2L, slot: 11}", "      - {class: PH2L, slot: 13}").find("conveyor.sorting.slots[11].slot"),
            std::string::npos);
  EXPECT_NE(error("      - {class: PH2L, slot: 11}", "      - {class: PH9, slot: 11}").find("conveyor.sorting.slots[11].class"),
            std::string::npos);
  EXPECT_NE(error("    reject_slot: 12", "    reject_slot: 40").find("conveyor.sorting.reject_slot"), std::string::npos);
  EXPECT_NE(error("    window_mm: [-80, 180]", "    window_mm: [180, -80]").find("conveyor.pick.window_mm"), std::string::npos);
  EXPECT_NE(error("    backend: sim\n    image_size", "    backend: v4l2\n    image_size").find("conveyor.camera.source"),
            std::string::npos);
  EXPECT_NE(error("  empty_belt_s: 3", "  empty_belt_s: 3\n  speed: 2").find("conveyor.speed"), std::string::npos);
  EXPECT_NE(error("    backend: sim\n    speed_mm_s", "    backend: modbus-tcp\n    modbus: {port: 0}\n    speed_mm_s").find("conveyor.belt.modbus.port"),
            std::string::npos);
  EXPECT_NE(error("    backend: sim\n    speed_mm_s", "    backend: modbus-tcp\n    modbus: {counts_per_mm: 10, encoder: 3}\n    speed_mm_s")
                .find("conveyor.belt.modbus.encoder"),
            std::string::npos);
  EXPECT_EQ(error("  empty_belt_s: 3", "  empty_belt_s: 3"), "");
}

}  // namespace
}  // namespace picker
