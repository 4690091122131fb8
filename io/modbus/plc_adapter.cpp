#include "io/modbus/plc_adapter.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "io/modbus/word_codec.hpp"

namespace picker::plc {

using packml::Command;

PlcAdapter::PlcAdapter(PlcImage& image, const PlcConfig& config)
    : image_(image), word_order_(config.word_order), heartbeat_timeout_ms_(config.heartbeat_timeout_ms) {
  const ControlImage c = image_.control();
  last_cmd_seq_ = cmd_ack_ = c.holding[hr::kCmdSeq];
  last_gripper_seq_ = gripper_ack_ = c.holding[hr::kGripperSeq];
  heartbeat_changes_seen_ = c.heartbeat_changes;
}

void PlcAdapter::take(PlcStation& station, std::chrono::steady_clock::time_point now) {
  const ControlImage c = image_.control();
  if (c.server_faults != server_faults_seen_) {
    server_faults_seen_ = c.server_faults;
    station.plcInterfaceFault(c.last_server_fault);
  }
  takeCommandSequence(c, station);
  static constexpr std::array<std::pair<int, Command>, 9> kCoilCommands = {{
      {coil::kReset, Command::kReset}, {coil::kStart, Command::kStart}, {coil::kStop, Command::kStop},
      {coil::kHold, Command::kHold}, {coil::kUnhold, Command::kUnhold}, {coil::kSuspend, Command::kSuspend},
      {coil::kUnsuspend, Command::kUnsuspend}, {coil::kAbort, Command::kAbort}, {coil::kClear, Command::kClear},
  }};
  const auto set = [&c](int bit) { return (c.coils & (1u << bit)) != 0; };
  for (const auto& [bit, cmd] : kCoilCommands) {
    if (set(bit)) {
      station.command(cmd);
      coils_handled_ |= 1u << bit;
    }
  }
  // Each taken before the call: a call that throws is not repeated every tick.
  if (set(coil::kBinExchanged)) {
    coils_handled_ |= 1u << coil::kBinExchanged;
    station.binExchanged();
  }
  if (set(coil::kGripperOpen)) {
    coils_handled_ |= 1u << coil::kGripperOpen;
    gripper_result_ = station.gripperCommand(1);
  }
  if (set(coil::kGripperClose)) {
    coils_handled_ |= 1u << coil::kGripperClose;
    gripper_result_ = station.gripperCommand(2);
  }
  watchHeartbeat(c, station, now);
}

// CmdSeq: UnitMode first, then CntrlCmd (0: the mode only); GripperSeq: GripperCmd (0: nothing).
void PlcAdapter::takeCommandSequence(const ControlImage& c, PlcStation& station) {
  if (c.holding[hr::kCmdSeq] != last_cmd_seq_) {
    last_cmd_seq_ = c.holding[hr::kCmdSeq];
    const int mode = c.holding[hr::kUnitMode];
    const int cmd = c.holding[hr::kCntrlCmd];
    cmd_result_ = packml::validUnitMode(mode) ? station.setUnitMode(static_cast<packml::UnitMode>(mode))
                                              : CommandResult::kInvalidValue;
    if (cmd_result_ == CommandResult::kAccepted && cmd != 0)
      cmd_result_ = packml::validCommand(cmd) ? station.command(static_cast<Command>(cmd)) : CommandResult::kInvalidValue;
    cmd_ack_ = last_cmd_seq_;
  }
  if (c.holding[hr::kGripperSeq] != last_gripper_seq_) {
    last_gripper_seq_ = c.holding[hr::kGripperSeq];
    const int g = c.holding[hr::kGripperCmd];
    gripper_result_ = g == 0 ? CommandResult::kAccepted : station.gripperCommand(g);
    gripper_ack_ = last_gripper_seq_;
  }
}

void PlcAdapter::watchHeartbeat(const ControlImage& c, PlcStation& station,
                                std::chrono::steady_clock::time_point now) {
  if (c.heartbeat_changes != heartbeat_changes_seen_) {
    heartbeat_changes_seen_ = c.heartbeat_changes;
    heartbeat_armed_ = heartbeat_timeout_ms_ > 0;
    heartbeat_last_change_ = now;
    station.plcHeartbeatSeen();
  } else if (heartbeat_armed_ &&
             now - heartbeat_last_change_ > std::chrono::duration<double, std::milli>(heartbeat_timeout_ms_)) {
    heartbeat_armed_ = false;  // re-arms on the next change
    station.plcHeartbeatLost(heartbeat_timeout_ms_);
  }
}

RunRecipe PlcAdapter::recipe() const {
  const ControlImage c = image_.control();
  return {c.holding[hr::kPartId], c.holding[hr::kPlaceSlot], c.holding[hr::kTargetCount]};
}

void PlcAdapter::publish(const StationStatus& st, std::chrono::steady_clock::time_point now) {
  if (!started_) started_ = now;
  StatusImage s;
  auto& r = s.input;
  const WordOrder wo = word_order_;
  const auto u16 = [](double v, double scale, double max) {
    return static_cast<uint16_t>(std::lround(std::clamp(v * scale, 0.0, max)));
  };
  r[ir::kStateCurrent] = static_cast<uint16_t>(st.state);
  r[ir::kUnitModeCurrent] = static_cast<uint16_t>(st.unit_mode);
  r[ir::kCmdAck] = cmd_ack_;
  r[ir::kCmdResult] = static_cast<uint16_t>(cmd_result_);
  r[ir::kStopReason] = static_cast<uint16_t>(st.stop_reason);
  r[ir::kWarning] = static_cast<uint16_t>(st.warning);
  const auto real_ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now - *started_).count();
  r[ir::kHeartbeat] = static_cast<uint16_t>(real_ms / 100);
  encodeU32(st.parts_placed, wo, &r[ir::kPartsPlaced]);
  encodeU32(st.parts_failed, wo, &r[ir::kPartsFailed]);
  encodeU32(st.bins_exchanged, wo, &r[ir::kBinsExchanged]);
  encodeU32(st.pushes, wo, &r[ir::kPushes]);
  encodeU32(st.cycles, wo, &r[ir::kCycles]);
  r[ir::kPartsSeen] = static_cast<uint16_t>(st.parts_seen);
  r[ir::kCycleTimeMs] = static_cast<uint16_t>(std::min(65535.0, st.last_cycle_ms));
  r[ir::kPerceptionTimeMs] = static_cast<uint16_t>(std::min(65535.0, st.last_perception_ms));
  r[ir::kCycleRobotMs] = static_cast<uint16_t>(std::min(65535.0, st.last_cycle_robot_ms));
  r[ir::kCycleGripperMs] = static_cast<uint16_t>(std::min(65535.0, st.last_cycle_gripper_ms));
  r[ir::kGripperState] = static_cast<uint16_t>(st.gripper);
  r[ir::kGripperAck] = gripper_ack_;
  r[ir::kGripperResult] = static_cast<uint16_t>(gripper_result_);
  r[ir::kPartIdCurrent] = static_cast<uint16_t>(st.part_id);
  const Eigen::Vector3d t = st.last_grasp.translation();
  const Eigen::Vector3d rpy = rpyDegFromRotation(st.last_grasp.linear());
  for (int i = 0; i < 3; ++i) {
    encodeF32(static_cast<float>(t[i]), wo, &r[ir::kLastGraspPose + 2 * i]);
    encodeF32(static_cast<float>(rpy[i]), wo, &r[ir::kLastGraspPose + 6 + 2 * i]);
  }
  r[ir::kLastScore] = u16(st.last_score, 1000, 1000);
  r[ir::kBeltSpeed] = u16(std::abs(st.belt_speed_mm_s), 10, 65535);
  encodeU32(st.bits_missed, wo, &r[ir::kBitsMissed]);
  encodeU32(st.bits_rejected, wo, &r[ir::kBitsRejected]);
  r[ir::kLastClass] = static_cast<uint16_t>(st.last_class + 1);
  r[ir::kLastAngle] = static_cast<uint16_t>(std::clamp<long>(std::lround(st.last_angle_deg * 100), 0, 17999));
  r[ir::kLastHeading] = static_cast<uint16_t>(std::clamp<long>(std::lround(st.last_heading_deg * 100), 0, 35999));
  r[ir::kBitsTracked] = static_cast<uint16_t>(std::clamp(st.bits_tracked, 0, 65535));
  for (int i = 0; i < ir::kClassPlacedWords; ++i)
    r[ir::kClassPlaced + i] = static_cast<uint16_t>(st.class_placed[static_cast<size_t>(i)] & 0xFFFF);

  using packml::State;
  uint32_t d = 0;
  const auto bit = [&d](int i, bool v) {
    if (v) d |= 1u << i;
  };
  bit(di::kReady, st.state == State::kIdle);
  bit(di::kRunning, st.state == State::kExecute);
  bit(di::kHeld, st.state == State::kHeld);
  bit(di::kSuspended, st.state == State::kSuspended);
  bit(di::kComplete, st.state == State::kComplete);
  bit(di::kStopped, st.state == State::kStopped);
  bit(di::kAborted, st.state == State::kAborted);
  bit(di::kPartInGripper, st.gripper == GripperState::kHolding);
  bit(di::kGripperOpen, st.gripper == GripperState::kOpen);
  bit(di::kGripperClosed, st.gripper == GripperState::kHolding || st.gripper == GripperState::kClosedEmpty);
  bit(di::kHeartbeatBit, (real_ms / 500) % 2 == 1);
  bit(di::kRobotMoving, st.robot_moving);
  bit(di::kCameraOk, st.camera_ok);
  bit(di::kRobotOk, st.robot_ok);
  bit(di::kWarningActive, st.warning != Warning::kNone);
  s.discrete = d;
  s.coils_handled = coils_handled_;
  coils_handled_ = 0;
  image_.exchange(s);
}

}  // namespace picker::plc
