#include "sim/can_gripper_sim.hpp"

#include <linux/can/error.h>

#include <cmath>

#include "core/guarded.hpp"
#include "io/gripper/canopen_protocol.hpp"

namespace picker::sim {
namespace co = canopen;

CanGripperSimOptions canGripperSimOptions(const GripperConfig& g) {
  CanGripperSimOptions o;
  o.node_id = g.can.node_id;
  o.stroke_mm = g.stroke_mm;
  o.full_stroke_time_ms = g.close_time_ms;
  o.part_width_mm = g.can.sim_part_width_mm;
  return o;
}

CanGripperSim::CanGripperSim(const CanGripperSimOptions& options, std::unique_ptr<CanBus> bus)
    : o_(options), bus_(std::move(bus)), position_mm_(options.stroke_mm), target_mm_(options.stroke_mm) {}

CanGripperSim::~CanGripperSim() { stop(); }

void CanGripperSim::start() {
  if (running_) return;
  running_ = true;
  thread_ = std::thread([this] { runGuarded("sim", "CAN gripper simulator", [this] { loop(); }); });
}

void CanGripperSim::stop() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
}

void CanGripperSim::setSilent(bool silent) {
  std::lock_guard<std::mutex> lock(mutex_);
  silent_ = silent;
}
void CanGripperSim::sendBusOff() {
  std::lock_guard<std::mutex> lock(mutex_);
  pending_bus_off_ = true;
}
void CanGripperSim::setPartWidthMm(double w) {
  std::lock_guard<std::mutex> lock(mutex_);
  o_.part_width_mm = w;
}
void CanGripperSim::setError(uint8_t code) {
  std::lock_guard<std::mutex> lock(mutex_);
  error_ = code;
}
int CanGripperSim::nmtState() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return state_;
}
double CanGripperSim::positionMm() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return position_mm_;
}

void CanGripperSim::loop() {
  while (running_) {
    auto r = bus_->receive(5);
    if (!r) return;  // the station end closed
    std::lock_guard<std::mutex> lock(mutex_);
    const TimePoint now = clock_.now();
    if (r.value() && !silent_) handle(*r.value(), now);
    step(now);
    if (pending_bus_off_) {
      pending_bus_off_ = false;
      CanFrame e{};
      e.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
      e.can_dlc = CAN_ERR_DLC;
      bus_->send(e);
    }
  }
}

void CanGripperSim::handle(const CanFrame& f, TimePoint now) {
  const uint32_t node = static_cast<uint32_t>(o_.node_id);
  const uint32_t id = f.can_id & CAN_SFF_MASK;
  if (id == co::kNmt && f.can_dlc >= 2 && (f.data[1] == node || f.data[1] == 0)) {
    switch (f.data[0]) {
      case co::kNmtStart: state_ = co::kStateOperational; break;
      case co::kNmtPreOperational: state_ = co::kStatePreOperational; break;
      case co::kNmtResetNode:
      case co::kNmtResetCommunication:
        heartbeat_ms_ = 0;
        moving_ = false;
        state_ = co::kStateBootUp;
        sendHeartbeat();  // the boot-up message
        state_ = co::kStatePreOperational;
        break;
      default: break;
    }
    last_heartbeat_ = now;
    sendHeartbeat();
    return;
  }
  if (id != co::kSdoRequest + node || f.can_dlc < 8) return;
  const uint16_t index = static_cast<uint16_t>(f.data[1] | (f.data[2] << 8));
  const uint8_t sub = f.data[3];
  const uint32_t value = f.data[4] | (f.data[5] << 8) | (f.data[6] << 16) | (static_cast<uint32_t>(f.data[7]) << 24);
  auto answer = [&](uint8_t cmd, uint32_t code) {
    bus_->send(makeCanFrame(co::kSdoAnswer + node, {cmd, f.data[1], f.data[2], sub, static_cast<uint8_t>(code),
                                                    static_cast<uint8_t>(code >> 8), static_cast<uint8_t>(code >> 16),
                                                    static_cast<uint8_t>(code >> 24)}));
  };
  auto abort = [&](uint32_t code) { answer(co::kSdoAbort, code); };
  if (sub != 0) return abort(co::kAbortNoObject);
  switch (index) {
    case co::kProducerHeartbeatMs: heartbeat_ms_ = static_cast<uint16_t>(value); break;
    case co::kStroke:
      if (value / 10.0 > o_.stroke_mm + 0.05) return abort(co::kAbortValueRange);
      break;
    case co::kForce: force_n_ = value / 10.0; break;
    case co::kTargetPosition:
      if (value / 10.0 > o_.stroke_mm + 0.05) return abort(co::kAbortValueRange);
      target_mm_ = value / 10.0;
      break;
    case co::kCommand:
      if (state_ != co::kStateOperational) return abort(co::kAbortWrongState);
      if (value == 1) {
        moving_ = std::abs(target_mm_ - position_mm_) > 1e-6;
        gripped_ = false;
      } else {
        moving_ = false;
      }
      last_step_ = now;
      break;
    default: return abort(co::kAbortNoObject);
  }
  answer(co::kSdoDownloadDone, 0);
  if (index == co::kCommand) sendStatus();
}

void CanGripperSim::step(TimePoint now) {
  if (silent_) return;
  if (moving_) {
    const double dt_ms = toS(now - last_step_) * 1000.0;
    const double travel = o_.stroke_mm * dt_ms / o_.full_stroke_time_ms;
    const double dir = target_mm_ < position_mm_ ? -1.0 : 1.0;
    double next = position_mm_ + dir * travel;
    if ((dir < 0 && next <= target_mm_) || (dir > 0 && next >= target_mm_)) next = target_mm_;
    if (dir < 0 && o_.part_width_mm > 0 && next <= o_.part_width_mm && position_mm_ >= o_.part_width_mm) {
      next = o_.part_width_mm;
      gripped_ = true;
      moving_ = false;
    }
    position_mm_ = next;
    if (position_mm_ == target_mm_) moving_ = false;
    if (!moving_) sendStatus();
  }
  last_step_ = now;
  if (heartbeat_ms_ > 0 && toS(now - last_heartbeat_) * 1000.0 >= heartbeat_ms_) {
    last_heartbeat_ = now;
    sendHeartbeat();
  }
  if (state_ == co::kStateOperational && toS(now - last_pdo_) * 1000.0 >= o_.pdo_period_ms) sendStatus();
}

void CanGripperSim::sendStatus() {
  if (state_ != co::kStateOperational) return;
  last_pdo_ = clock_.now();
  uint8_t bits = 0;
  if (moving_) bits |= co::kStatusMoving;
  if (!moving_ && position_mm_ == target_mm_) bits |= co::kStatusAtTarget;
  if (gripped_) bits |= co::kStatusGripped;
  if (error_) bits |= co::kStatusFault;
  const auto pos = static_cast<uint16_t>(std::lround(position_mm_ * 10.0));
  bus_->send(makeCanFrame(co::kTpdo1 + static_cast<uint32_t>(o_.node_id),
                          {bits, static_cast<uint8_t>(pos & 0xFF), static_cast<uint8_t>(pos >> 8), error_}));
}

void CanGripperSim::sendHeartbeat() {
  bus_->send(makeCanFrame(co::kHeartbeat + static_cast<uint32_t>(o_.node_id), {state_}));
}

}  // namespace picker::sim
