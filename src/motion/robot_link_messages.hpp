#pragma once
// What the two ends of the DDS robot link accept from each other. A sample arrives from the
// network: whatever Cyclone DDS deserializes is checked here before a pose reaches a robot or the
// station. A motion target must be finite with a unit quaternion (a zero or scaled one is not
// taken as identity), a move names at least one waypoint, every speed lies in (0, 1], the blend is
// finite and at most kMaxLinkBlendMm, and a kind or motion status is one the link defines.
#include <cstdint>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "core/pose.hpp"
#include "motion/path.hpp"
#include "picker_msgs.h"

namespace picker {

enum class LinkRequestKind : uint8_t { kMove = 0, kStop = 1, kClearFault = 2, kToolOpen = 3, kToolClose = 4 };
enum class LinkMotionStatus : uint8_t { kIdle = 0, kMoving = 1, kDone = 2, kFault = 3, kStopped = 4 };

// The most waypoints one request may carry: a pick's approach, grasp and retreat need a handful.
inline constexpr uint32_t kMaxLinkWaypoints = 64;
// A larger blend is no zone but a wrong unit (metres taken as millimetres, say).
inline constexpr double kMaxLinkBlendMm = 500.0;

struct LinkRequest {
  uint32_t id = 0;
  LinkRequestKind kind = LinkRequestKind::kStop;
  motion::Path path;  // millimetres, in the robot base frame
};

struct LinkState {
  Pose base_T_tcp = Pose::Identity();
  uint32_t last_request_id = 0;
  uint32_t active_request_id = 0;
  uint32_t waypoints_passed = 0;
  LinkMotionStatus motion_status = LinkMotionStatus::kIdle;
  bool tool_closed = false;
  std::string fault;
};

// The error names the request and the field that is wrong.
Expected<LinkRequest> decodeMotionRequest(const picker_msgs_msg_dds__MotionRequest_& m);
Expected<LinkState> decodeRobotState(const picker_msgs_msg_dds__RobotState_& s);
// A ROS 2 pose (metres, quaternion) as a station pose, or why it is not one.
Expected<Pose> decodePose(const geometry_msgs_msg_dds__Pose_& m);

}  // namespace picker
