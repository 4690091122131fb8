#pragma once
// Robot contract: every call returns at once. moveAlong() starts a Cartesian path of the TCP in the
// base frame (motion/path.hpp); from its return, status() says moving until the path's last point
// is reached, and counts the points passed on the way. stop() halts motion at once (Abort). A
// fault stays until clearFault() succeeds.
#include <cstddef>
#include <string>

#include <memory>

#include "core/error.hpp"
#include "core/guarded.hpp"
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

// A robot whose calls never throw: an exception in the driver is a fault of the robot, named, in
// the status it gives and in the Error of the call that threw.
class GuardedRobot final : public Robot {
 public:
  explicit GuardedRobot(std::unique_ptr<Robot> robot) : robot_(std::move(robot)) {}
  Status connect() override { return guard_.call("connect", [&] { return robot_->connect(); }); }
  void disconnect() override { guard_.run("disconnect", [&] { robot_->disconnect(); }); }
  Status moveAlong(const motion::Path& path) override {
    return guard_.call("moveAlong", [&] { return robot_->moveAlong(path); });
  }
  void stop() override { guard_.run("stop", [&] { robot_->stop(); }); }
  RobotStatus status() override {
    return guard_.call("status", [&] { return robot_->status(); }, [](std::string text) {
      RobotStatus s;
      s.connected = true;  // it answered, with an exception: a fault, not a lost link
      s.fault = std::move(text);
      return s;
    });
  }
  Status clearFault() override { return guard_.call("clearFault", [&] { return robot_->clearFault(); }); }

 private:
  std::unique_ptr<Robot> robot_;
  ExceptionGuard guard_{"robot"};
};

}  // namespace picker
