#include "motion/robot_link_messages.hpp"

#include <cmath>
#include <cstring>

namespace picker {
namespace {

// A quaternion off unit length by more than this is a sender's bug, not rounding.
constexpr double kQuaternionTolerance = 1e-3;
// Positions beyond this (metres) are no robot's workspace: a garbage double, not a target.
constexpr double kMaxReachM = 100.0;
// The fault text a robot may send is shown in logs and the PLC's fault text: bounded (bytes).
constexpr size_t kMaxFaultChars = 512;

bool finite(double v) { return std::isfinite(v); }

}  // namespace

Expected<Pose> decodePose(const geometry_msgs_msg_dds__Pose_& m) {
  const auto& p = m.position;
  const auto& o = m.orientation;
  if (!finite(p.x) || !finite(p.y) || !finite(p.z)) return Error{"position is not finite"};
  if (std::abs(p.x) > kMaxReachM || std::abs(p.y) > kMaxReachM || std::abs(p.z) > kMaxReachM)
    return Error{"position is more than " + std::to_string(static_cast<int>(kMaxReachM)) + " m from the base"};
  if (!finite(o.x) || !finite(o.y) || !finite(o.z) || !finite(o.w)) return Error{"orientation is not finite"};
  const Eigen::Quaterniond q(o.w, o.x, o.y, o.z);
  if (std::abs(q.norm() - 1.0) > kQuaternionTolerance)
    return Error{"orientation is not a unit quaternion (norm " + std::to_string(q.norm()) + ")"};
  Pose pose = Pose::Identity();
  pose.translation() = Eigen::Vector3d(p.x, p.y, p.z) * 1000.0;
  pose.linear() = q.normalized().toRotationMatrix();
  return pose;
}

Expected<LinkRequest> decodeMotionRequest(const picker_msgs_msg_dds__MotionRequest_& m) {
  const std::string where = "motion request " + std::to_string(m.id) + ": ";
  LinkRequest r;
  r.id = m.id;
  if (m.kind > static_cast<uint8_t>(LinkRequestKind::kToolClose))
    return Error{where + "unknown kind " + std::to_string(m.kind)};
  r.kind = static_cast<LinkRequestKind>(m.kind);
  if (r.kind != LinkRequestKind::kMove) return r;
  if (m.waypoints._length == 0 || m.waypoints._buffer == nullptr) return Error{where + "a move names no waypoint"};
  if (m.waypoints._length > kMaxLinkWaypoints)
    return Error{where + std::to_string(m.waypoints._length) + " waypoints, at most " + std::to_string(kMaxLinkWaypoints)};
  const auto speedOk = [](double f) { return finite(f) && f > 0.0 && f <= 1.0; };
  if (!speedOk(m.speed_fraction))
    return Error{where + "speed_fraction " + std::to_string(m.speed_fraction) + " is not in (0, 1]"};
  const uint32_t speeds = m.speed_fractions._buffer ? m.speed_fractions._length : 0;
  if (speeds != 0 && speeds != m.waypoints._length)
    return Error{where + std::to_string(speeds) + " speed_fractions for " + std::to_string(m.waypoints._length) +
                 " waypoints: give one per waypoint, or none"};
  if (!finite(m.blend_mm) || m.blend_mm < 0.0 || m.blend_mm > kMaxLinkBlendMm)
    return Error{where + "blend_mm " + std::to_string(m.blend_mm) + " is not in [0, " +
                 std::to_string(static_cast<int>(kMaxLinkBlendMm)) + "]"};
  r.path.blend_mm = m.blend_mm;
  r.path.contact = m.contact;
  for (uint32_t i = 0; i < m.waypoints._length; ++i) {
    auto p = decodePose(m.waypoints._buffer[i]);
    if (!p) return Error{where + "waypoint " + std::to_string(i) + ": " + p.error().message};
    const double f = speeds ? m.speed_fractions._buffer[i] : m.speed_fraction;
    if (!speedOk(f))
      return Error{where + "speed_fractions[" + std::to_string(i) + "] " + std::to_string(f) + " is not in (0, 1]"};
    r.path.points.push_back({p.value(), f});
  }
  return r;
}

Expected<LinkState> decodeRobotState(const picker_msgs_msg_dds__RobotState_& s) {
  LinkState st;
  auto p = decodePose(s.tcp.pose);
  if (!p) return Error{"robot state: tcp: " + p.error().message};
  st.base_T_tcp = p.value();
  if (s.motion_status > static_cast<uint8_t>(LinkMotionStatus::kStopped))
    return Error{"robot state: unknown motion_status " + std::to_string(s.motion_status)};
  st.motion_status = static_cast<LinkMotionStatus>(s.motion_status);
  st.last_request_id = s.last_request_id;
  st.active_request_id = s.active_request_id;
  st.waypoints_passed = s.waypoints_passed;
  st.tool_closed = s.tool_closed;
  if (s.fault) st.fault.assign(s.fault, strnlen(s.fault, kMaxFaultChars));
  return st;
}

}  // namespace picker
