#pragma once
// Gripper backend `can`: a CANopen-style electric gripper (canopen_protocol.hpp) on any CanBus.
// connect(): NMT reset communication, wait for boot-up, SDO writes of heartbeat period, stroke
// and force, NMT start, wait for heartbeat Operational. open()/close(): SDO writes of target and
// command (one round trip, bounded by sdo_timeout_ms). status(): from the last TPDO1; lost when
// no heartbeat came for heartbeat_timeout_ms or the bus closed; fault on bus-off, a fault bit,
// or the node leaving Operational.
#include <atomic>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>

#include "core/clock.hpp"
#include "core/config.hpp"
#include "io/can/can_bus.hpp"
#include "io/gripper/gripper.hpp"

namespace picker {

class CanopenGripper final : public Gripper {
 public:
  CanopenGripper(const GripperConfig& config, std::unique_ptr<CanBus> bus);
  ~CanopenGripper() override;
  Status connect() override;
  void disconnect() override;
  Status open() override;
  Status close() override;
  GripperStatus status() override;

  // Finger gap from the last status PDO.
  double positionMm() const;

 private:
  Status sdoWrite(uint16_t index, uint8_t sub, uint32_t value, int bytes);
  Status waitFor(const std::function<bool()>& done, double timeout_ms, const char* what);
  void receiveLoop();
  Status moveTo(double gap_mm);

  GripperConfig config_;
  std::unique_ptr<CanBus> bus_;
  std::thread rx_;
  std::atomic<bool> running_{false};

  mutable std::mutex mutex_;
  std::condition_variable changed_;
  bool connected_ = false;
  bool bus_gone_ = false;
  std::string fault_;
  int nmt_state_ = -1;
  TimePoint last_heartbeat_{};
  uint64_t boot_ups_ = 0;
  uint8_t status_bits_ = 0;
  double position_mm_ = -1;
  uint8_t error_code_ = 0;
  bool pdo_seen_ = false;
  bool commanded_ = false;  // a move since connect
  // The SDO answer awaited (one request at a time).
  std::mutex sdo_mutex_;
  bool sdo_answered_ = false;
  CanFrame sdo_answer_{};
  SteadyClock clock_;
};

}  // namespace picker
