// The register table against the adapter that maps it: every row has a place, and every row
// carries what the station says, in the configured word order.
#include "io/modbus/plc_adapter.hpp"

#include <gtest/gtest.h>

#include <functional>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "io/modbus/word_codec.hpp"

namespace picker::plc {
namespace {

using packml::Command;
using packml::State;
using packml::UnitMode;
using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;

int tableSize(Table t) {
  switch (t) {
    case Table::kHoldingRegister: return hr::kCount;
    case Table::kInputRegister: return ir::kCount;
    case Table::kCoil: return coil::kCount;
    case Table::kDiscreteInput: return di::kCount;
  }
  return 0;
}

TEST(RegisterTable, RowsFitTheirTableWithoutOverlapAndRegistersLeaveNoGap) {
  std::map<Table, std::vector<int>> owner;  // address -> row index, -1 free
  for (Table t : {Table::kHoldingRegister, Table::kInputRegister, Table::kCoil, Table::kDiscreteInput})
    owner[t].assign(static_cast<size_t>(tableSize(t)), -1);
  std::map<Table, std::set<std::string>> names;  // a coil and a discrete input may share one
  const auto& rows = registerMap();
  for (size_t i = 0; i < rows.size(); ++i) {
    const Entry& e = rows[i];
    EXPECT_TRUE(names[e.table].insert(e.name).second) << e.name << " named twice in one table";
    ASSERT_GE(e.address, 0) << e.name;
    ASSERT_LE(e.address + e.words, tableSize(e.table)) << e.name << " runs past its table's kCount";
    for (int a = e.address; a < e.address + e.words; ++a) {
      int& o = owner[e.table][static_cast<size_t>(a)];
      EXPECT_EQ(o, -1) << e.name << " overlaps " << (o >= 0 ? rows[static_cast<size_t>(o)].name : "");
      o = static_cast<int>(i);
    }
  }
  // Registers are read in blocks: no word of either register table is left out of the map.
  for (Table t : {Table::kHoldingRegister, Table::kInputRegister})
    for (int a = 0; a < tableSize(t); ++a)
      EXPECT_NE(owner[t][static_cast<size_t>(a)], -1) << "register " << a << " has no row";
}

// Records what the adapter hands the station, in order.
class RecordingStation final : public PlcStation {
 public:
  std::vector<std::string> calls;
  CommandResult result = CommandResult::kAccepted;
  CommandResult setUnitMode(UnitMode m) override {
    calls.push_back(std::string("mode ") + packml::name(m));
    return result;
  }
  CommandResult command(Command c) override {
    calls.push_back(std::string("command ") + packml::name(c));
    return result;
  }
  CommandResult gripperCommand(int cmd) override {
    calls.push_back("gripper " + std::to_string(cmd));
    return cmd == 1 || cmd == 2 ? result : CommandResult::kInvalidValue;
  }
  void binExchanged() override { calls.push_back("bin exchanged"); }
  void plcHeartbeatSeen() override { calls.push_back("heartbeat seen"); }
  void plcHeartbeatLost(double ms) override { calls.push_back("heartbeat lost " + std::to_string(int(ms))); }
  void plcInterfaceFault(const std::string& text) override { calls.push_back("interface fault: " + text); }
};

StationStatus distinctiveStatus() {
  StationStatus s;
  s.state = State::kExecute;
  s.unit_mode = UnitMode::kMaintenance;
  s.stop_reason = StopReason::kBinEmpty;
  s.warning = Warning::kGraspFailed;
  s.part_id = 2;
  s.parts_placed = 0x00010002;
  s.parts_failed = 70000;
  s.bins_exchanged = 0x00030004;
  s.pushes = 0x00070008;
  s.cycles = 123456;
  s.parts_seen = 9;
  s.last_cycle_ms = 4321.4;
  s.last_perception_ms = 80000;  // past 65535: saturates
  s.last_cycle_robot_ms = 3210.6;
  s.last_cycle_gripper_ms = 600;
  s.gripper = GripperState::kHolding;
  s.last_grasp = Pose::Identity();
  s.last_grasp.translation() = Eigen::Vector3d(101.5, -202.25, 303.0);
  s.last_score = 0.8765;
  s.robot_moving = true;
  s.robot_ok = true;
  s.camera_ok = true;
  s.belt_speed_mm_s = -123.45;
  s.bits_missed = 0x00050006;
  s.bits_rejected = 7;
  s.last_class = 4;
  s.last_angle_deg = 45.678;
  s.last_heading_deg = 359.999;  // rounds past the range: clamped
  s.bits_tracked = 3;
  for (size_t i = 0; i < s.class_placed.size(); ++i) s.class_placed[i] = 65536 + 10 + static_cast<uint32_t>(i);
  return s;
}

class AdapterTest : public ::testing::TestWithParam<WordOrder> {
 protected:
  AdapterTest() {
    config.word_order = GetParam();
    config.heartbeat_timeout_ms = 1000;
  }
  PlcConfig config;
  PlcImage image;
  RecordingStation station;
  const Clock::time_point t0 = Clock::now();
};

// Every input register row, decoded as a PLC decodes it, against the status it came from. A row
// the test does not know fails: a new row must be mapped and checked here.
TEST_P(AdapterTest, EveryInputRegisterRowCarriesTheStatus) {
  PlcAdapter adapter(image, config);
  image.setHolding(hr::kCmdSeq, 7);
  adapter.take(station, t0);  // the baseline: CmdAck 7
  const StationStatus s = distinctiveStatus();
  adapter.publish(s, t0);
  adapter.publish(s, t0 + milliseconds(1234));
  const auto r = image.takeStatus().input;
  const WordOrder wo = GetParam();
  const auto u32 = [&](int a) { return static_cast<double>(decodeU32(&r[static_cast<size_t>(a)], wo)); };
  const auto f32 = [&](int a) { return static_cast<double>(decodeF32(&r[static_cast<size_t>(a)], wo)); };
  const std::map<std::string, std::function<void(const Entry&)>> expect = {
      {"StateCurrent", [&](const Entry& e) { EXPECT_EQ(r[e.address], 6); }},
      {"UnitModeCurrent", [&](const Entry& e) { EXPECT_EQ(r[e.address], 2); }},
      {"CmdAck", [&](const Entry& e) { EXPECT_EQ(r[e.address], 7); }},
      {"CmdResult", [&](const Entry& e) { EXPECT_EQ(r[e.address], 0); }},
      {"StopReason", [&](const Entry& e) { EXPECT_EQ(r[e.address], 3); }},
      {"Warning", [&](const Entry& e) { EXPECT_EQ(r[e.address], 1); }},
      {"Heartbeat", [&](const Entry& e) { EXPECT_EQ(r[e.address], 12); }},
      {"PartsPlaced", [&](const Entry& e) { EXPECT_EQ(u32(e.address), 0x00010002); }},
      {"PartsFailed", [&](const Entry& e) { EXPECT_EQ(u32(e.address), 70000); }},
      {"Cycles", [&](const Entry& e) { EXPECT_EQ(u32(e.address), 123456); }},
      {"PartsSeen", [&](const Entry& e) { EXPECT_EQ(r[e.address], 9); }},
      {"CycleTimeMs", [&](const Entry& e) { EXPECT_EQ(r[e.address], 4321); }},
      {"PerceptionTimeMs", [&](const Entry& e) { EXPECT_EQ(r[e.address], 65535); }},
      {"CycleRobotMs", [&](const Entry& e) { EXPECT_EQ(r[e.address], 3210); }},
      {"CycleGripperMs", [&](const Entry& e) { EXPECT_EQ(r[e.address], 600); }},
      {"GripperState", [&](const Entry& e) { EXPECT_EQ(r[e.address], 3); }},
      {"GripperAck", [&](const Entry& e) { EXPECT_EQ(r[e.address], 0); }},
      {"GripperResult", [&](const Entry& e) { EXPECT_EQ(r[e.address], 0); }},
      {"PartIdCurrent", [&](const Entry& e) { EXPECT_EQ(r[e.address], 2); }},
      {"LastGraspPose",
       [&](const Entry& e) {
         EXPECT_FLOAT_EQ(f32(e.address), 101.5);
         EXPECT_FLOAT_EQ(f32(e.address + 2), -202.25);
         EXPECT_FLOAT_EQ(f32(e.address + 4), 303.0);
         for (int i = 6; i < 12; i += 2) EXPECT_NEAR(f32(e.address + i), 0.0, 1e-9);
       }},
      {"LastScore", [&](const Entry& e) { EXPECT_EQ(r[e.address], 877); }},
      {"BinsExchanged", [&](const Entry& e) { EXPECT_EQ(u32(e.address), 0x00030004); }},
      {"Pushes", [&](const Entry& e) { EXPECT_EQ(u32(e.address), 0x00070008); }},
      {"BeltSpeed", [&](const Entry& e) { EXPECT_EQ(r[e.address], 1235); }},
      {"BitsMissed", [&](const Entry& e) { EXPECT_EQ(u32(e.address), 0x00050006); }},
      {"BitsRejected", [&](const Entry& e) { EXPECT_EQ(u32(e.address), 7); }},
      {"LastClass", [&](const Entry& e) { EXPECT_EQ(r[e.address], 5); }},
      {"LastAngle", [&](const Entry& e) { EXPECT_EQ(r[e.address], 4568); }},
      {"LastHeading", [&](const Entry& e) { EXPECT_EQ(r[e.address], 35999); }},
      {"BitsTracked", [&](const Entry& e) { EXPECT_EQ(r[e.address], 3); }},
      {"ClassPlaced",
       [&](const Entry& e) {
         for (int i = 0; i < e.words; ++i) EXPECT_EQ(r[e.address + i], 10 + i) << "class " << i;
       }},
  };
  for (const Entry& e : registerMap()) {
    if (e.table != Table::kInputRegister) continue;
    const auto it = expect.find(e.name);
    if (it == expect.end()) {
      ADD_FAILURE() << "input register row " << e.name << " is not checked: map it and add it here";
      continue;
    }
    SCOPED_TRACE(e.name);
    it->second(e);
  }
}

TEST_P(AdapterTest, EveryDiscreteInputRowCarriesTheStatus) {
  PlcAdapter adapter(image, config);
  struct Case {
    State state;
    GripperState gripper;
    bool moving, robot_ok, camera_ok;
    Warning warning;
    int elapsed_ms;
  };
  for (const Case& c : {Case{State::kIdle, GripperState::kHolding, true, false, true, Warning::kNone, 600},
                        Case{State::kAborted, GripperState::kOpen, false, true, false, Warning::kNothingFound, 1200},
                        Case{State::kExecute, GripperState::kClosedEmpty, false, false, false, Warning::kNone, 1600}}) {
    StationStatus s;
    s.state = c.state;
    s.gripper = c.gripper;
    s.robot_moving = c.moving;
    s.robot_ok = c.robot_ok;
    s.camera_ok = c.camera_ok;
    s.warning = c.warning;
    adapter.publish(s, t0);
    adapter.publish(s, t0 + milliseconds(c.elapsed_ms));
    const uint32_t d = image.takeStatus().discrete;
    const std::map<std::string, bool> expect = {
        {"Ready", c.state == State::kIdle},
        {"Running", c.state == State::kExecute},
        {"Held", c.state == State::kHeld},
        {"Suspended", c.state == State::kSuspended},
        {"Complete", c.state == State::kComplete},
        {"Stopped", c.state == State::kStopped},
        {"Aborted", c.state == State::kAborted},
        {"PartInGripper", c.gripper == GripperState::kHolding},
        {"GripperOpen", c.gripper == GripperState::kOpen},
        {"GripperClosed", c.gripper == GripperState::kHolding || c.gripper == GripperState::kClosedEmpty},
        {"HeartbeatBit", (c.elapsed_ms / 500) % 2 == 1},
        {"RobotMoving", c.moving},
        {"CameraOk", c.camera_ok},
        {"RobotOk", c.robot_ok},
        {"WarningActive", c.warning != Warning::kNone},
    };
    for (const Entry& e : registerMap()) {
      if (e.table != Table::kDiscreteInput) continue;
      const auto it = expect.find(e.name);
      if (it == expect.end()) {
        ADD_FAILURE() << "discrete input row " << e.name << " is not checked: map it and add it here";
        continue;
      }
      EXPECT_EQ(((d >> e.address) & 1) == 1, it->second) << e.name << " in " << packml::name(c.state);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(WordOrders, AdapterTest, ::testing::Values(WordOrder::kAbcd, WordOrder::kCdab),
                         [](const auto& info) { return info.param == WordOrder::kAbcd ? "abcd" : "cdab"; });

class Adapter : public ::testing::Test {
 protected:
  PlcConfig config;
  PlcImage image;
  RecordingStation station;
  const Clock::time_point t0 = Clock::now();
};

TEST_F(Adapter, ACommandSequenceHandsTheModeThenTheCommandAndAcknowledgesIt) {
  image.setHolding(hr::kCmdSeq, 5);  // before the adapter: the baseline, not a command
  image.setHolding(hr::kCntrlCmd, 2);
  PlcAdapter adapter(image, config);
  adapter.take(station, t0);
  EXPECT_TRUE(station.calls.empty());

  image.setHolding(hr::kUnitMode, 2);
  image.setHolding(hr::kCmdSeq, 6);
  adapter.take(station, t0);
  EXPECT_EQ(station.calls, (std::vector<std::string>{"mode Maintenance", "command Start"}));
  adapter.publish({}, t0);
  auto r = image.takeStatus().input;
  EXPECT_EQ(r[ir::kCmdAck], 6);
  EXPECT_EQ(r[ir::kCmdResult], 0);

  // A refused mode refuses the command with it; the station's answer is what CmdResult says.
  station.calls.clear();
  station.result = CommandResult::kRejectedInState;
  image.setHolding(hr::kCmdSeq, 7);
  adapter.take(station, t0);
  EXPECT_EQ(station.calls, (std::vector<std::string>{"mode Maintenance"}));
  adapter.publish({}, t0);
  r = image.takeStatus().input;
  EXPECT_EQ(r[ir::kCmdAck], 7);
  EXPECT_EQ(r[ir::kCmdResult], 1);
  adapter.take(station, t0);  // no change of CmdSeq: nothing again
  EXPECT_EQ(station.calls.size(), 1u);
}

// pickerd serves the image before the supervisor's first tick: a PLC may write its first command
// in between, and it is taken, not swallowed into the baseline (and acknowledged as if done).
TEST_F(Adapter, ACommandWrittenBeforeTheFirstTakeIsTaken) {
  PlcAdapter adapter(image, config);
  image.setHolding(hr::kCntrlCmd, 1);
  image.setHolding(hr::kCmdSeq, 1);
  image.setHolding(hr::kGripperCmd, 1);
  image.setHolding(hr::kGripperSeq, 1);
  adapter.take(station, t0);
  EXPECT_EQ(station.calls, (std::vector<std::string>{"mode Production", "command Reset", "gripper 1"}));
}

TEST_F(Adapter, ValuesOutOfRangeAreInvalidWithoutReachingTheStation) {
  PlcAdapter adapter(image, config);
  adapter.take(station, t0);
  image.setHolding(hr::kUnitMode, 9);
  image.setHolding(hr::kCmdSeq, 1);
  adapter.take(station, t0);
  adapter.publish({}, t0);
  EXPECT_EQ(image.takeStatus().input[ir::kCmdResult], 2);
  image.setHolding(hr::kUnitMode, 1);
  image.setHolding(hr::kCntrlCmd, 10);
  image.setHolding(hr::kCmdSeq, 2);
  adapter.take(station, t0);
  adapter.publish({}, t0);
  EXPECT_EQ(image.takeStatus().input[ir::kCmdResult], 2);
  EXPECT_EQ(station.calls, (std::vector<std::string>{"mode Production"}));
}

TEST_F(Adapter, CoilsAreTakenInTheMapsOrderAndClearedOnce) {
  PlcAdapter adapter(image, config);
  adapter.take(station, t0);
  for (int c : {coil::kGripperClose, coil::kBinExchanged, coil::kStart, coil::kReset}) image.setCoil(c, true);
  adapter.take(station, t0);
  EXPECT_EQ(station.calls,
            (std::vector<std::string>{"command Reset", "command Start", "bin exchanged", "gripper 2"}));
  adapter.publish({}, t0);
  EXPECT_EQ(image.takeStatus().coils_handled, (1u << coil::kReset) | (1u << coil::kStart) |
                                                  (1u << coil::kBinExchanged) | (1u << coil::kGripperClose));
  EXPECT_EQ(image.control().coils, 0u);
  station.calls.clear();
  adapter.take(station, t0);
  EXPECT_TRUE(station.calls.empty());
  adapter.publish({}, t0);
  EXPECT_EQ(image.takeStatus().coils_handled, 0u);
}

TEST_F(Adapter, TheGripperSequenceAnswersInGripperResult) {
  PlcAdapter adapter(image, config);
  adapter.take(station, t0);
  image.setHolding(hr::kGripperCmd, 3);
  image.setHolding(hr::kGripperSeq, 1);
  adapter.take(station, t0);
  adapter.publish({}, t0);
  auto r = image.takeStatus().input;
  EXPECT_EQ(r[ir::kGripperAck], 1);
  EXPECT_EQ(r[ir::kGripperResult], 2);
  image.setHolding(hr::kGripperCmd, 1);
  image.setHolding(hr::kGripperSeq, 2);
  adapter.take(station, t0);
  adapter.publish({}, t0);
  r = image.takeStatus().input;
  EXPECT_EQ(r[ir::kGripperAck], 2);
  EXPECT_EQ(r[ir::kGripperResult], 0);
  EXPECT_EQ(station.calls, (std::vector<std::string>{"gripper 3", "gripper 1"}));
}

TEST_F(Adapter, TheHeartbeatWatchdogArmsOnTheFirstChangeAndFiresOncePerLoss) {
  config.heartbeat_timeout_ms = 200;
  PlcAdapter adapter(image, config);
  adapter.take(station, t0);
  adapter.take(station, t0 + milliseconds(5000));  // never changed: not armed
  EXPECT_TRUE(station.calls.empty());
  image.setHolding(hr::kPlcHeartbeat, 1);
  adapter.take(station, t0 + milliseconds(5000));
  adapter.take(station, t0 + milliseconds(5200));  // at the limit: not yet
  adapter.take(station, t0 + milliseconds(5201));
  adapter.take(station, t0 + milliseconds(9000));  // once per loss
  EXPECT_EQ(station.calls, (std::vector<std::string>{"heartbeat seen", "heartbeat lost 200"}));
  image.setHolding(hr::kPlcHeartbeat, 2);
  adapter.take(station, t0 + milliseconds(9001));
  adapter.take(station, t0 + milliseconds(9300));
  EXPECT_EQ(station.calls.size(), 4u);
  EXPECT_EQ(station.calls[3], "heartbeat lost 200");
}

TEST_F(Adapter, EachServerRestartIsOneInterfaceFaultBeforeTheRequestsOfThatTick) {
  PlcAdapter adapter(image, config);
  adapter.take(station, t0);
  EXPECT_TRUE(station.calls.empty());
  image.reportServerFault("first");
  image.setCoil(coil::kStop, true);
  const auto tick = [&] {
    adapter.take(station, t0);
    adapter.publish({}, t0);
  };
  tick();
  tick();  // reported once
  image.reportServerFault("second");
  image.reportServerFault("third");  // two restarts between ticks: the latest text, once
  tick();
  EXPECT_EQ(station.calls, (std::vector<std::string>{"interface fault: first", "command Stop", "interface fault: third"}));
}

TEST_F(Adapter, TheRecipeIsWhatThePlcWrote) {
  PlcAdapter adapter(image, config);
  image.setHolding(hr::kPartId, 1);
  image.setHolding(hr::kPlaceSlot, 3);
  image.setHolding(hr::kTargetCount, 40);
  const RunRecipe r = adapter.recipe();
  EXPECT_EQ(r.part_id, 1);
  EXPECT_EQ(r.place_slot, 3);
  EXPECT_EQ(r.target_count, 40);
}

}  // namespace
}  // namespace picker::plc
