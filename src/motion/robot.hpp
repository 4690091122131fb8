#pragma once
// Robot contract: every call returns at once. moveTo() starts a Cartesian move of the TCP in the
// base frame; status() is polled until !moving. stop() halts motion at once (Abort). A fault
// stays until clearFault() succeeds.
#include <string>

#include "core/error.hpp"
#include "core/pose.hpp"

namespace picker {

struct RobotStatus {
  bool connected = false;
  bool moving = false;
  Pose base_T_tcp = Pose::Identity();
  std::string fault;  // empty: none
};

class Robot {
 public:
  virtual ~Robot() = default;
  Robot() = default;
  Robot(const Robot&) = delete;
  Robot& operator=(const Robot&) = delete;

  virtual Status connect() = 0;
  virtual void disconnect() = 0;
  // speed_fraction in (0, 1] of the configured speed and acceleration limits.
  virtual Status moveTo(const Pose& base_T_tcp, double speed_fraction) = 0;
  virtual void stop() = 0;
  virtual RobotStatus status() = 0;
  virtual Status clearFault() = 0;
};

}  // namespace picker
