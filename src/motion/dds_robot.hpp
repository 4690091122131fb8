#pragma once
// Robot backend `dds`: motion requests out, robot state in, over Cyclone DDS (io/dds), on
// rt/<namespace>/motion_request and rt/<namespace>/robot_state with ROS 2 type names (see
// docs/robot-link.md). Reliable, keep-last QoS both ways; the state reader requests a deadline of
// robot.dds.deadline_ms: a missed deadline, no writer left, or no state for twice the deadline
// means the robot is lost (status().connected false: fault RobotLost).
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/clock.hpp"
#include "core/config.hpp"
#include "motion/robot.hpp"

namespace picker {

struct RobotLinkTopics {
  std::string motion_request, robot_state;
};
RobotLinkTopics robotLinkTopics(const std::string& ns);

class DdsRobot final : public Robot {
 public:
  explicit DdsRobot(const RobotConfig& config);
  ~DdsRobot() override;
  Status connect() override;
  void disconnect() override;
  // The whole path in one request: the robot blends it (docs/robot-link.md).
  Status moveAlong(const motion::Path& path) override;
  void stop() override;
  RobotStatus status() override;
  // Reconnects first when the robot was lost, then asks the robot to clear its fault.
  Status clearFault() override;
  // Tool output of a robot that drives the gripper itself (kind 3/4).
  Status setTool(bool closed);
  bool toolClosed();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace picker
