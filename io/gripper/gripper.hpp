#pragma once
// Gripper contract: open()/close() return at once; status() is polled. The numbering of
// GripperState is the PLC register map's (GripperState input register).
#include <string>

#include "core/error.hpp"

namespace picker {

enum class GripperState : int {
  kUnknown = 0, kOpen = 1, kClosedEmpty = 2, kHolding = 3, kMoving = 4, kFault = 5,
};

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
