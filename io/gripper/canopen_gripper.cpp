#include "io/gripper/canopen_gripper.hpp"

#include <cmath>
#include <functional>

#include "core/guarded.hpp"
#include "core/log.hpp"
#include "io/gripper/canopen_protocol.hpp"

namespace picker {
namespace co = canopen;
namespace {

std::string hex(uint32_t v, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%0*X", digits, v);
  return buf;
}

uint16_t tenths(double v) { return static_cast<uint16_t>(std::clamp(std::lround(v * 10.0), 0L, 65535L)); }

}  // namespace

CanopenGripper::CanopenGripper(const GripperConfig& config, std::unique_ptr<CanBus> bus)
    : config_(config), bus_(std::move(bus)) {}

CanopenGripper::~CanopenGripper() {
  running_ = false;
  if (rx_.joinable()) rx_.join();
}

void CanopenGripper::receiveLoop() {
  const uint32_t node = static_cast<uint32_t>(config_.can.node_id);
  while (running_) {
    auto r = bus_->receive(20);
    std::lock_guard<std::mutex> lock(mutex_);
    if (!r) {
      if (!bus_gone_) log::error("gripper", "can: " + r.error().message);
      bus_gone_ = true;
      changed_.notify_all();
      return;
    }
    if (!r.value()) continue;
    const CanFrame& f = *r.value();
    if (isErrorFrame(f)) {
      if (isBusOff(f)) {
        fault_ = "CAN bus-off on " + bus_->name();
        log::error("gripper", fault_);
      }
      changed_.notify_all();
      continue;
    }
    const uint32_t id = f.can_id & CAN_SFF_MASK;
    if (id == co::kHeartbeat + node && f.can_dlc >= 1) {
      nmt_state_ = f.data[0];
      last_heartbeat_ = clock_.now();
      if (nmt_state_ == co::kStateBootUp) ++boot_ups_;
    } else if (id == co::kTpdo1 + node && f.can_dlc >= 4) {
      status_bits_ = f.data[0];
      position_mm_ = (f.data[1] | (f.data[2] << 8)) / 10.0;
      error_code_ = f.data[3];
      pdo_seen_ = true;
    } else if (id == co::kSdoAnswer + node) {
      sdo_answer_ = f;
      sdo_answered_ = true;
    }
    changed_.notify_all();
  }
}

Status CanopenGripper::waitFor(const std::function<bool()>& done, double timeout_ms, const char* what) {
  std::unique_lock<std::mutex> lock(mutex_);
  const bool ok = changed_.wait_for(lock, std::chrono::duration<double, std::milli>(timeout_ms),
                                    [&] { return bus_gone_ || done(); });
  if (bus_gone_) return Error{"gripper (can): " + bus_->name() + " closed"};
  if (!ok)
    return Error{"gripper (can): node " + std::to_string(config_.can.node_id) + " sent no " + what + " within " +
                 std::to_string(static_cast<int>(timeout_ms)) + " ms on " + bus_->name()};
  return success();
}

Status CanopenGripper::sdoWrite(uint16_t index, uint8_t sub, uint32_t value, int bytes) {
  std::lock_guard<std::mutex> one(sdo_mutex_);
  const uint32_t node = static_cast<uint32_t>(config_.can.node_id);
  const uint8_t cmd = bytes == 1 ? co::kSdoDownload1 : bytes == 2 ? co::kSdoDownload2 : co::kSdoDownload4;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    sdo_answered_ = false;
  }
  const CanFrame req = makeCanFrame(co::kSdoRequest + node,
                                    {cmd, static_cast<uint8_t>(index & 0xFF), static_cast<uint8_t>(index >> 8), sub,
                                     static_cast<uint8_t>(value), static_cast<uint8_t>(value >> 8),
                                     static_cast<uint8_t>(value >> 16), static_cast<uint8_t>(value >> 24)});
  if (auto s = bus_->send(req); !s) return Error{"gripper (can): " + s.error().message};
  const std::string object = hex(index, 4) + ":" + std::to_string(sub);
  std::unique_lock<std::mutex> lock(mutex_);
  const bool ok = changed_.wait_for(lock, std::chrono::duration<double, std::milli>(config_.can.sdo_timeout_ms), [&] {
    if (bus_gone_ || !sdo_answered_) return bus_gone_;
    const auto& a = sdo_answer_;
    return (a.data[1] | (a.data[2] << 8)) == index && a.data[3] == sub;
  });
  if (bus_gone_) return Error{"gripper (can): " + bus_->name() + " closed"};
  if (!ok)
    return Error{"gripper (can): no SDO answer from node " + std::to_string(node) + " for " + object + " within " +
                 std::to_string(static_cast<int>(config_.can.sdo_timeout_ms)) + " ms"};
  const auto& a = sdo_answer_;
  if (a.data[0] == co::kSdoAbort) {
    const uint32_t code = a.data[4] | (a.data[5] << 8) | (a.data[6] << 16) | (static_cast<uint32_t>(a.data[7]) << 24);
    return Error{"gripper (can): node " + std::to_string(node) + " refused the write of " + object +
                 " (SDO abort " + hex(code, 8) + ")"};
  }
  if (a.data[0] != co::kSdoDownloadDone)
    return Error{"gripper (can): unexpected SDO answer " + hex(a.data[0], 2) + " for " + object};
  return success();
}

Status CanopenGripper::connect() {
  running_ = false;
  if (rx_.joinable()) rx_.join();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    connected_ = false;
    bus_gone_ = false;
    fault_.clear();
    nmt_state_ = -1;
    pdo_seen_ = false;
    commanded_ = false;
  }
  const uint64_t boots = boot_ups_;  // the receive thread is not running here
  running_ = true;
  rx_ = std::thread([this] {
    if (runGuarded("gripper", "can receive thread", [this] { receiveLoop(); })) return;
    std::lock_guard<std::mutex> lock(mutex_);  // as a lost bus: faulted until the next connect
    bus_gone_ = true;
    connected_ = false;
    changed_.notify_all();
  });
  const uint8_t node = static_cast<uint8_t>(config_.can.node_id);
  if (auto s = bus_->send(makeCanFrame(co::kNmt, {co::kNmtResetCommunication, node})); !s)
    return Error{"gripper (can): " + s.error().message};
  if (auto s = waitFor([&] { return boot_ups_ > boots; }, config_.can.heartbeat_timeout_ms, "boot-up after NMT reset"); !s) return s;
  const double heartbeat_ms = std::max(10.0, config_.can.heartbeat_timeout_ms / 4);
  if (auto s = sdoWrite(co::kProducerHeartbeatMs, 0, static_cast<uint32_t>(heartbeat_ms), 2); !s) return s;
  if (auto s = sdoWrite(co::kStroke, 0, tenths(config_.stroke_mm), 2); !s) return s;
  if (auto s = sdoWrite(co::kForce, 0, tenths(config_.can.force_n), 2); !s) return s;
  if (auto s = bus_->send(makeCanFrame(co::kNmt, {co::kNmtStart, node})); !s)
    return Error{"gripper (can): " + s.error().message};
  if (auto s = waitFor([&] { return nmt_state_ == co::kStateOperational; }, config_.can.heartbeat_timeout_ms, "Operational heartbeat"); !s)
    return s;
  std::lock_guard<std::mutex> lock(mutex_);
  connected_ = true;
  log::info("gripper", "can: node " + std::to_string(node) + " operational on " + bus_->name());
  return success();
}

void CanopenGripper::disconnect() {
  if (running_) {
    bus_->send(makeCanFrame(co::kNmt, {co::kNmtPreOperational, static_cast<uint8_t>(config_.can.node_id)}));
    running_ = false;
  }
  if (rx_.joinable()) rx_.join();
  std::lock_guard<std::mutex> lock(mutex_);
  connected_ = false;
}

Status CanopenGripper::moveTo(double gap_mm) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!connected_) return Error{"gripper (can): not connected"};
    if (!fault_.empty()) return Error{"gripper (can): in fault: " + fault_};
  }
  if (auto s = sdoWrite(co::kTargetPosition, 0, tenths(gap_mm), 2); !s) return s;
  if (auto s = sdoWrite(co::kCommand, 0, 1, 1); !s) return s;
  std::lock_guard<std::mutex> lock(mutex_);
  commanded_ = true;
  // The next status PDO describes this move, not the last one.
  status_bits_ = co::kStatusMoving;
  return success();
}

Status CanopenGripper::open() { return moveTo(config_.stroke_mm); }
Status CanopenGripper::close() { return moveTo(0.0); }

double CanopenGripper::positionMm() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return position_mm_;
}

GripperStatus CanopenGripper::status() {
  std::lock_guard<std::mutex> lock(mutex_);
  GripperStatus s;
  const bool heartbeat_fresh =
      last_heartbeat_ != TimePoint{} && toS(clock_.now() - last_heartbeat_) * 1000.0 <= config_.can.heartbeat_timeout_ms;
  s.connected = connected_ && !bus_gone_ && heartbeat_fresh;
  if (!s.connected) {
    s.state = GripperState::kUnknown;
    if (connected_ && !bus_gone_ && !heartbeat_fresh)
      s.fault = "gripper (can): no heartbeat from node " + std::to_string(config_.can.node_id) + " for over " +
                std::to_string(static_cast<int>(config_.can.heartbeat_timeout_ms)) + " ms";
    return s;
  }
  if (!fault_.empty()) s.fault = fault_;
  else if (nmt_state_ != co::kStateOperational)
    s.fault = "gripper (can): node " + std::to_string(config_.can.node_id) + " left Operational (NMT state " +
              hex(static_cast<uint32_t>(nmt_state_), 2) + ")";
  else if (status_bits_ & co::kStatusFault)
    s.fault = "gripper (can): node " + std::to_string(config_.can.node_id) + " reports error " + hex(error_code_, 2);
  if (!s.fault.empty()) {
    s.state = GripperState::kFault;
    return s;
  }
  if (!pdo_seen_) s.state = GripperState::kUnknown;
  else if (status_bits_ & co::kStatusMoving) s.state = GripperState::kMoving;
  else if (status_bits_ & co::kStatusGripped) s.state = GripperState::kHolding;
  else if (position_mm_ >= config_.stroke_mm - 1.0) s.state = GripperState::kOpen;
  else if (position_mm_ <= 1.0) s.state = GripperState::kClosedEmpty;
  else s.state = commanded_ ? GripperState::kMoving : GripperState::kUnknown;
  return s;
}

}  // namespace picker
