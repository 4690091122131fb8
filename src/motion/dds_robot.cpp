#include "motion/dds_robot.hpp"

#include <algorithm>
#include <thread>

#include "core/log.hpp"
#include "io/dds/dds_link.hpp"
#include "motion/robot_link_messages.hpp"

namespace picker {

RobotLinkTopics robotLinkTopics(const std::string& ns) {
  return {"rt/" + ns + "/motion_request", "rt/" + ns + "/robot_state"};
}

struct DdsRobot::Impl {
  RobotConfig config;
  RobotLinkTopics topics;
  SteadyClock clock;
  std::mutex mutex;
  dds::Entity participant, writer, reader;
  bool connected = false;
  std::string lost;  // why the robot is lost, when it is
  uint32_t next_id = 0, pending_id = 0;
  bool have_state = false;
  TimePoint last_state{};
  Pose tcp = Pose::Identity();
  uint32_t last_request_id = 0, active_request_id = 0, waypoints_passed = 0;
  LinkMotionStatus motion_status = LinkMotionStatus::kIdle;
  bool tool_closed = false;
  std::string fault;
  // Why the last robot state was refused (a NaN pose, an unknown status): a fault until clearFault.
  std::string malformed;

  // Drains the reader into the cached state; notes a loss. A malformed state leaves the cached one
  // as it was and faults the robot: the station never moves on a pose it cannot trust.
  void poll() {
    if (!reader) return;
    auto n = dds::takeEach<picker_msgs_msg_dds__RobotState_>(reader, [&](const picker_msgs_msg_dds__RobotState_& s) {
      last_state = clock.now();
      auto st = decodeRobotState(s);
      if (!st) {
        if (malformed.empty()) log::error("robot", "dds: " + st.error().message);
        malformed = st.error().message;
        return;
      }
      tcp = st->base_T_tcp;
      last_request_id = st->last_request_id;
      active_request_id = st->active_request_id;
      waypoints_passed = st->waypoints_passed;
      motion_status = st->motion_status;
      tool_closed = st->tool_closed;
      fault = st->fault;
      have_state = true;
    });
    if (!n) {
      markLost("robot (dds): " + n.error().message);
      return;
    }
    if (!connected) return;
    const int misses = dds::deadlineMissesSinceLastCall(reader);
    const double age_ms = toS(clock.now() - last_state) * 1000.0;
    if (misses > 0)
      markLost("robot (dds): no robot state on " + topics.robot_state + " within its " +
               std::to_string(static_cast<int>(config.dds.deadline_ms)) + " ms deadline");
    else if (dds::matchedWriters(reader) == 0)
      markLost("robot (dds): the robot's state writer on " + topics.robot_state + " is gone");
    else if (age_ms > 2 * config.dds.deadline_ms)
      markLost("robot (dds): last robot state on " + topics.robot_state + " is " + std::to_string(static_cast<int>(age_ms)) +
               " ms old");
  }

  void markLost(const std::string& why) {
    if (!connected) return;
    connected = false;
    lost = why;
    log::error("robot", why);
  }

  Status send(LinkRequestKind kind, const motion::Path& path, uint32_t* id_out) {
    std::vector<geometry_msgs_msg_dds__Pose_> poses;
    std::vector<double> speeds;
    for (const auto& p : path.points) {
      poses.push_back(dds::toMsg(p.pose));
      speeds.push_back(std::clamp(p.speed_fraction, 0.01, 1.0));
    }
    picker_msgs_msg_dds__MotionRequest_ m{};
    m.header.stamp = dds::nowStamp();
    m.header.frame_id = const_cast<char*>("base");
    m.id = ++next_id;
    m.kind = static_cast<uint8_t>(kind);
    m.waypoints._buffer = poses.data();
    m.waypoints._length = m.waypoints._maximum = static_cast<uint32_t>(poses.size());
    m.waypoints._release = false;
    m.speed_fraction = speeds.empty() ? 1.0 : speeds.front();
    m.speed_fractions._buffer = speeds.data();
    m.speed_fractions._length = m.speed_fractions._maximum = static_cast<uint32_t>(speeds.size());
    m.speed_fractions._release = false;
    m.blend_mm = path.blend_mm;
    m.contact = path.contact;
    if (id_out) *id_out = m.id;
    return dds::write(writer, &m, topics.motion_request);
  }
};

DdsRobot::DdsRobot(const RobotConfig& config) : impl_(std::make_unique<Impl>()) {
  impl_->config = config;
  impl_->topics = robotLinkTopics(config.dds.ns);
}

DdsRobot::~DdsRobot() = default;

Status DdsRobot::connect() {
  std::unique_lock<std::mutex> lock(impl_->mutex);
  auto& d = *impl_;
  d.connected = false;
  d.lost.clear();
  if (!d.participant) {
    auto p = dds::createParticipant(d.config.dds.domain_id, "robot (dds)");
    if (!p) return p.error();
    d.participant = std::move(p.value());
    auto w = dds::createWriter(d.participant, &picker_msgs_msg_dds__MotionRequest__desc, d.topics.motion_request,
                               {.reliable = true, .depth = 16});
    if (!w) return Error{"robot (dds): " + w.error().message};
    d.writer = std::move(w.value());
  }
  // A fresh reader each time: its deadline counts start again.
  d.reader.reset();
  auto r = dds::createReader(d.participant, &picker_msgs_msg_dds__RobotState__desc, d.topics.robot_state,
                             {.reliable = true, .depth = 1, .deadline_ms = d.config.dds.deadline_ms});
  if (!r) return Error{"robot (dds): " + r.error().message};
  d.reader = std::move(r.value());
  d.have_state = false;
  d.malformed.clear();
  const TimePoint until = d.clock.now() + fromMs(d.config.dds.connect_timeout_ms);
  while (d.clock.now() < until) {
    d.poll();
    if (d.have_state) break;
    lock.unlock();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    lock.lock();
  }
  if (!d.have_state && !d.malformed.empty())
    return Error{"robot (dds): every robot state on " + d.topics.robot_state + " was refused: " + d.malformed};
  if (!d.have_state) {
    const int policy = dds::incompatibleQosPolicy(d.reader);
    if (policy != 0)
      return Error{"robot (dds): the writer on " + d.topics.robot_state + " offers QoS this station cannot accept (policy " +
                   std::to_string(policy) + (policy == DDS_DEADLINE_QOS_POLICY_ID
                                                 ? ": deadline; it must offer at most " +
                                                       std::to_string(static_cast<int>(d.config.dds.deadline_ms)) + " ms"
                                                 : std::string()) +
                   ")"};
    return Error{"robot (dds): no robot state on " + d.topics.robot_state + " (domain " +
                 std::to_string(d.config.dds.domain_id) + ") within " +
                 std::to_string(static_cast<int>(d.config.dds.connect_timeout_ms)) + " ms"};
  }
  // The good state that connected is the latest: a bad one before it (a bridge's zeroed first
  // sample) does not fault the robot it found.
  d.malformed.clear();
  d.pending_id = d.last_request_id;
  d.next_id = std::max(d.next_id, d.last_request_id);
  d.connected = true;
  log::info("robot", "dds: robot state on " + d.topics.robot_state + ", requests on " + d.topics.motion_request);
  return success();
}

void DdsRobot::disconnect() {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->connected = false;
  impl_->reader.reset();
}

Status DdsRobot::moveAlong(const motion::Path& path) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  auto& d = *impl_;
  d.poll();
  if (!d.connected) return Error{d.lost.empty() ? "robot (dds): not connected" : d.lost, ErrorCode::kDisconnected};
  if (!d.fault.empty()) return Error{"robot (dds): in fault: " + d.fault};
  if (!d.malformed.empty()) return Error{"robot (dds): malformed " + d.malformed};
  if (path.points.empty()) return Error{"robot (dds): a move needs at least one waypoint"};
  if (path.points.size() > kMaxLinkWaypoints)
    return Error{"robot (dds): " + std::to_string(path.points.size()) + " waypoints in one move, the link carries at most " +
                 std::to_string(kMaxLinkWaypoints)};
  if (!(path.blend_mm >= 0.0 && path.blend_mm <= kMaxLinkBlendMm))
    return Error{"robot (dds): blend " + std::to_string(path.blend_mm) + " mm is not in [0, " +
                 std::to_string(static_cast<int>(kMaxLinkBlendMm)) + "]"};
  uint32_t id = 0;
  if (auto s = d.send(LinkRequestKind::kMove, path, &id); !s) return s;
  d.pending_id = id;
  return success();
}

void DdsRobot::stop() {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  auto& d = *impl_;
  if (!d.writer) return;
  uint32_t id = 0;
  if (d.send(LinkRequestKind::kStop, {}, &id)) d.pending_id = id;
}

RobotStatus DdsRobot::status() {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  auto& d = *impl_;
  d.poll();
  RobotStatus s;
  s.connected = d.connected;
  s.base_T_tcp = d.tcp;
  if (!d.connected) {
    s.fault = d.lost;
    return s;
  }
  s.fault = d.fault;
  if (s.fault.empty() && !d.malformed.empty()) s.fault = "robot (dds): malformed " + d.malformed;
  if (s.fault.empty() && d.motion_status == LinkMotionStatus::kFault) s.fault = "robot (dds): the robot reports a fault";
  s.moving = d.last_request_id != d.pending_id || d.motion_status == LinkMotionStatus::kMoving;
  // Points passed count for the request this end sent last, nothing older.
  if (d.active_request_id == d.pending_id || d.last_request_id == d.pending_id) s.waypoints_passed = d.waypoints_passed;
  return s;
}

Status DdsRobot::clearFault() {
  auto& d = *impl_;
  bool lost = false;
  {
    std::lock_guard<std::mutex> lock(d.mutex);
    d.poll();
    lost = !d.connected;
  }
  // Clearing a lost robot means finding it again first.
  if (lost)
    if (auto s = connect(); !s) return s;
  {
    std::lock_guard<std::mutex> lock(d.mutex);
    d.malformed.clear();
    uint32_t id = 0;
    if (auto s = d.send(LinkRequestKind::kClearFault, {}, &id); !s) return s;
    d.pending_id = id;
  }
  const TimePoint until = d.clock.now() + fromMs(1000);
  while (d.clock.now() < until) {
    {
      std::lock_guard<std::mutex> lock(d.mutex);
      d.poll();
      if (d.last_request_id == d.pending_id) {
        if (d.fault.empty() && d.malformed.empty() && d.motion_status != LinkMotionStatus::kFault) return success();
        return Error{"robot (dds): fault not cleared: " + (d.fault.empty() ? d.malformed : d.fault)};
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return Error{"robot (dds): no answer to clear-fault within 1000 ms"};
}

Status DdsRobot::setTool(bool closed) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  auto& d = *impl_;
  if (!d.connected) return Error{"robot (dds): not connected", ErrorCode::kDisconnected};
  uint32_t id = 0;
  if (auto s = d.send(closed ? LinkRequestKind::kToolClose : LinkRequestKind::kToolOpen, {}, &id); !s) return s;
  d.pending_id = id;
  return success();
}

bool DdsRobot::toolClosed() {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->poll();
  return impl_->tool_closed;
}

}  // namespace picker
