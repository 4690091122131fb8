#include "io/gripper/dio_gripper.hpp"

namespace picker {
namespace {
int channel(const std::map<std::string, int>& m, const char* name) {
  const auto it = m.find(name);
  return it == m.end() ? -1 : it->second;
}
}  // namespace

DioGripper::DioGripper(const GripperConfig& config, const DioConfig& dio_config, DigitalIo& dio, const Clock& clock)
    : config_(config), dio_(dio), clock_(clock) {
  valve_close_ = channel(dio_config.outputs, "valve_close");
  valve_open_ = channel(dio_config.outputs, "valve_open");
  part_present_ = channel(dio_config.inputs, "part_present");
}

Status DioGripper::connect() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (valve_close_ < 0 || part_present_ < 0)
    return Error{"gripper (dio): dio.outputs.valve_close and dio.inputs.part_present must be wired"};
  if (!dio_.connected()) return Error{"gripper (dio): the digital I/O is not connected"};
  connected_ = true;
  return success();
}

void DioGripper::disconnect() {
  std::lock_guard<std::mutex> lock(mutex_);
  connected_ = false;
}

Status DioGripper::command(bool close) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!connected_ || !dio_.connected()) return Error{"gripper (dio): not connected"};
  dio_.setOutput(valve_close_, close);
  if (valve_open_ >= 0) dio_.setOutput(valve_open_, !close);
  closing_ = close;
  commanded_ = true;
  done_at_ = clock_.now() + fromMs(config_.close_time_ms);
  return success();
}

Status DioGripper::open() { return command(false); }
Status DioGripper::close() { return command(true); }

GripperStatus DioGripper::status() {
  std::lock_guard<std::mutex> lock(mutex_);
  GripperStatus s;
  s.connected = connected_ && dio_.connected();
  if (!s.connected) return s;
  if (!commanded_) {
    s.state = GripperState::kUnknown;
  } else if (clock_.now() < done_at_) {
    s.state = GripperState::kMoving;
  } else if (!closing_) {
    s.state = GripperState::kOpen;
  } else {
    s.state = dio_.input(part_present_) ? GripperState::kHolding : GripperState::kClosedEmpty;
  }
  return s;
}

}  // namespace picker
