#pragma once
// Gripper contract: open()/close() return at once; status() is polled. GripperState is a PLC
// code (GripperState input register): core/plc_codes.hpp.
#include <memory>
#include <string>

#include "core/error.hpp"
#include "core/guarded.hpp"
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

// A gripper whose calls never throw: an exception in the driver is a fault of the gripper, named,
// in the status it gives and in the Error of the call that threw.
class GuardedGripper final : public Gripper {
 public:
  explicit GuardedGripper(std::unique_ptr<Gripper> gripper) : gripper_(std::move(gripper)) {}
  Status connect() override { return guard_.call("connect", [&] { return gripper_->connect(); }); }
  void disconnect() override { guard_.run("disconnect", [&] { gripper_->disconnect(); }); }
  Status open() override { return guard_.call("open", [&] { return gripper_->open(); }); }
  Status close() override { return guard_.call("close", [&] { return gripper_->close(); }); }
  GripperStatus status() override {
    return guard_.call("status", [&] { return gripper_->status(); }, [](std::string text) {
      GripperStatus s;
      s.connected = true;
      s.state = GripperState::kFault;
      s.fault = std::move(text);
      return s;
    });
  }

 private:
  std::unique_ptr<Gripper> gripper_;
  ExceptionGuard guard_{"gripper"};
};

}  // namespace picker
