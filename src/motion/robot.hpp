#pragma once
// Robot contract: every call returns at once. moveAlong() starts a Cartesian path of the TCP in the
// base frame (motion/path.hpp); from its return, status() says moving until the path's last point
// is reached, and counts the points passed on the way. stop() halts motion at once (Abort). A
// fault stays until clearFault() succeeds.
#include <cstddef>
#include <string>

#include "core/error.hpp"
#include "core/pose.hpp"
#include "motion/path.hpp"

namespace picker {

struct RobotStatus {
  bool connected = false;
  bool moving = false;
  Pose base_T_tcp = Pose::Identity();
  size_t waypoints_passed = 0;  // of the latest path: its points reached so far
  std::string fault;            // empty: none
};

class Robot {
 public:
  virtual ~Robot() = default;
  Robot() = default;
  Robot(const Robot&) = delete;
  Robot& operator=(const Robot&) = delete;

  virtual Status connect() = 0;
  virtual void disconnect() = 0;
  virtual Status moveAlong(const motion::Path& path) = 0;
  // One point, stopping there; speed_fraction in (0, 1] of the speed and acceleration limits.
  Status moveTo(const Pose& base_T_tcp, double speed_fraction) {
    return moveAlong(motion::Path::to(base_T_tcp, speed_fraction));
  }
  virtual void stop() = 0;
  virtual RobotStatus status() = 0;
  virtual Status clearFault() = 0;
};

}  // namespace picker
