#include "supervisor/supervisor.hpp"

#include "core/log.hpp"

// What the PLC adapter asks of the station (plc::PlcStation) beyond commands, and the typed status
// it publishes.
namespace picker {

using packml::Command;
using plc::CommandResult;

namespace {
const char* kLog = "supervisor";
}  // namespace

CommandResult Supervisor::setUnitMode(packml::UnitMode mode) {
  if (mode == unit_mode_) return CommandResult::kAccepted;
  if (!packml::robotStill(state_)) return CommandResult::kRejectedInState;
  unit_mode_ = mode;
  log::info(kLog, std::string("unit mode ") + packml::name(unit_mode_));
  return CommandResult::kAccepted;
}

void Supervisor::plcHeartbeatSeen() {
  if (warning_ == Warning::kPlcHeartbeatLost) warning_ = Warning::kNone;
}

Command Supervisor::plcLossAction() const {
  switch (config_.plc.heartbeat_loss_action) {
    case HeartbeatLossAction::kHold: return Command::kHold;
    case HeartbeatLossAction::kStop: return Command::kStop;
    case HeartbeatLossAction::kAbort: return Command::kAbort;
  }
  return Command::kHold;
}

void Supervisor::plcHeartbeatLost(double timeout_ms) {
  warning_ = Warning::kPlcHeartbeatLost;
  log::error("plc", "PLC heartbeat lost");
  const Command action = plcLossAction();
  if (packml::next(state_, action)) {
    command(action);
    fault(StopReason::kPlcHeartbeatLost, "plc",
          "no PlcHeartbeat change within " + std::to_string(static_cast<int>(timeout_ms)) + " ms");
  }
}

// The PLC's link broke as a lost heartbeat breaks it, and the station answers alike: a command the
// PLC sent just then may be lost, so a running station does not run on as if it had none.
void Supervisor::plcInterfaceFault(const std::string& text) {
  const Command action = plcLossAction();
  if (packml::next(state_, action)) {
    command(action);
    fault(StopReason::kPlcInterfaceFault, "plc", text);
  } else {  // nothing runs: logged, the state and its reason kept
    recordFault(StopReason::kPlcInterfaceFault, "plc", text);
  }
}

void Supervisor::publish() {
  if (plc_) plc_->publish(plcStatus(), wall_.now());
}

plc::StationStatus Supervisor::plcStatus() const {
  plc::StationStatus s;
  s.state = state_;
  s.unit_mode = unit_mode_;
  s.stop_reason = stop_reason_;
  s.warning = warning_;
  s.part_id = part_id_;
  s.parts_placed = counters_.parts_placed;
  s.parts_failed = counters_.parts_failed;
  s.bins_exchanged = counters_.bins_exchanged;
  s.pushes = counters_.pushes;
  s.cycles = counters_.cycles;
  s.parts_seen = counters_.parts_seen;
  s.last_cycle_ms = counters_.last_cycle_ms;
  s.last_perception_ms = counters_.last_perception_ms;
  s.last_cycle_robot_ms = counters_.last_cycle_robot_ms;
  s.last_cycle_gripper_ms = counters_.last_cycle_gripper_ms;
  s.gripper = gripper_status_.state;
  s.last_grasp = counters_.last_grasp;
  s.last_score = counters_.last_score;
  s.robot_moving = robot_status_.moving;
  s.robot_ok = robot_status_.connected && robot_status_.fault.empty();
  s.camera_ok = camera_ok_;
  s.belt_speed_mm_s = counters_.belt_speed_mm_s;
  s.bits_missed = counters_.bits_missed;
  s.bits_rejected = counters_.bits_rejected;
  s.last_class = counters_.last_class;
  s.last_angle_deg = counters_.last_angle_deg;
  s.last_heading_deg = counters_.last_heading_deg;
  s.bits_tracked = counters_.bits_tracked;
  for (size_t i = 0; i < s.class_placed.size() && i < counters_.class_placed.size(); ++i)
    s.class_placed[i] = counters_.class_placed[i];
  return s;
}

}  // namespace picker
