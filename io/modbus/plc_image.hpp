#pragma once
// The exchange between the PLC thread and the supervisor: one mutex-guarded snapshot, swapped
// once per supervisor tick. Neither side holds the lock for more than a copy.
#include <array>
#include <cstdint>
#include <mutex>
#include <string>

#include "io/modbus/register_map.hpp"

namespace picker::plc {

struct ControlImage {  // written by the PLC
  std::array<uint16_t, hr::kCount> holding{};
  uint32_t coils = 0;  // bit i = coil i currently 1 (a trigger not yet handled)
  uint64_t heartbeat_changes = 0;  // writes that changed PlcHeartbeat, since start
  uint64_t server_faults = 0;      // times the server threw and restarted, since start
  std::string last_server_fault;   // the latest one's text
};

struct StatusImage {  // written by the supervisor
  std::array<uint16_t, ir::kCount> input{};
  uint32_t discrete = 0;       // bit i = discrete input i
  uint32_t coils_handled = 0;  // coils to clear
};

class PlcImage {
 public:
  PlcImage() { control_.holding[hr::kUnitMode] = 1; }

  // Supervisor side: hand in status, take the PLC's latest control image.
  ControlImage exchange(const StatusImage& status) {
    std::lock_guard<std::mutex> lock(mutex_);
    status_.input = status.input;
    status_.discrete = status.discrete;
    status_.coils_handled |= status.coils_handled;
    control_.coils &= ~status.coils_handled;
    return control_;
  }

  // PLC side.
  StatusImage takeStatus() {
    std::lock_guard<std::mutex> lock(mutex_);
    StatusImage s = status_;
    status_.coils_handled = 0;
    return s;
  }
  void setHolding(int address, uint16_t value) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (address == hr::kPlcHeartbeat && control_.holding[address] != value)
      ++control_.heartbeat_changes;
    control_.holding[address] = value;
  }
  void setCoil(int address, bool value) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (value)
      control_.coils |= (1u << address);
    else
      control_.coils &= ~(1u << address);
  }
  // The server threw and restarts: every connection was dropped.
  void reportServerFault(const std::string& text) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++control_.server_faults;
    control_.last_server_fault = text;
  }
  ControlImage control() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return control_;
  }

 private:
  mutable std::mutex mutex_;
  ControlImage control_;
  StatusImage status_;
};

}  // namespace picker::plc
