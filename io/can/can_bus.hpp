#pragma once
// CAN transport contract: whole classic CAN frames (Linux `struct can_frame`) in and out.
// Backends: SocketCAN (a raw CAN_RAW socket on can0, vcan0 ...) and an in-process pair of
// endpoints over a socketpair, which carries the same frames to a simulated device.
// Error frames (can_id & CAN_ERR_FLAG) are delivered like data frames; CAN_ERR_BUSOFF in the
// id means the controller went bus-off.
#include <linux/can.h>
#include <linux/can/error.h>

#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "core/error.hpp"

namespace picker {

using CanFrame = struct can_frame;

CanFrame makeCanFrame(uint32_t id, std::initializer_list<uint8_t> data);
inline bool isErrorFrame(const CanFrame& f) { return (f.can_id & CAN_ERR_FLAG) != 0; }
inline bool isBusOff(const CanFrame& f) { return isErrorFrame(f) && (f.can_id & CAN_ERR_BUSOFF) != 0; }

class CanBus {
 public:
  virtual ~CanBus() = default;
  CanBus() = default;
  CanBus(const CanBus&) = delete;
  CanBus& operator=(const CanBus&) = delete;

  virtual Status send(const CanFrame& frame) = 0;
  // Waits up to timeout_ms; nullopt when nothing came. An error means the bus is gone.
  virtual Expected<std::optional<CanFrame>> receive(double timeout_ms) = 0;
  virtual std::string name() const = 0;
};

// A raw SocketCAN socket bound to `interface`, receiving error frames too.
Expected<std::unique_ptr<CanBus>> openSocketCan(const std::string& interface);
// Whether this kernel offers AF_CAN at all (the reason when not).
Status socketCanAvailable();

// Two connected endpoints: what one sends the other receives.
Expected<std::pair<std::unique_ptr<CanBus>, std::unique_ptr<CanBus>>> makeCanPipe(const std::string& name);

}  // namespace picker
