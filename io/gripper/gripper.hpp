#pragma once
// Gripper contract: open()/close() return at once; status() is polled. GripperState is a PLC
// code (GripperState input register): core/plc_codes.hpp.
#include <string>

#include "core/error.hpp"
#include "core/plc_codes.hpp"

namespace picker {

struct GripperStatus {
  bool connected = false;
  GripperState state = GripperState::kUnknown;
  std::string fault;  // empty: none
};

class Gripper {
 public:
  virtual ~Gripper() = default;
  Gripper() = default;
  Gripper(const Gripper&) = delete;
  Gripper& operator=(const Gripper&) = delete;

  virtual Status connect() = 0;
  virtual void disconnect() = 0;
  virtual Status open() = 0;
  virtual Status close() = 0;
  virtual GripperStatus status() = 0;
};

}  // namespace picker
