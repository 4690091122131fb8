#include "motion/robot_link_server.hpp"

#include <mutex>

#include "core/guarded.hpp"
#include "core/log.hpp"
#include "io/dds/dds_link.hpp"
#include "motion/dds_robot.hpp"
#include "motion/robot_link_messages.hpp"

namespace picker {

struct RobotLinkServer::Impl {
  RobotLinkServerOptions options;
  Robot& robot;
  RobotLinkTopics topics;
  dds::Entity participant, reader, writer;
  std::thread thread;
  std::atomic<bool> running{false}, silent{false};
  std::atomic<uint64_t> handled{0};
  // Executor state (the server thread only).
  uint32_t active_id = 0, last_id = 0, passed = 0;
  LinkMotionStatus motion = LinkMotionStatus::kIdle;
  bool tool_closed = false;
  std::string fault;
  ExceptionGuard guard{"robot-link"};
  RobotStatus last_status;

  Impl(const RobotLinkServerOptions& o, Robot& r) : options(o), robot(r), topics(robotLinkTopics(o.ns)) {}

  void handle(const picker_msgs_msg_dds__MotionRequest_& m) {
    ++handled;
    auto decoded = decodeMotionRequest(m);
    if (!decoded) {
      // Whoever sent it meant something this end cannot tell: a move under way stops too.
      robot.stop();
      return failed(m.id, decoded.error().message);
    }
    LinkRequest& r = decoded.value();
    switch (r.kind) {
      case LinkRequestKind::kMove:
        active_id = r.id;
        passed = 0;
        if (auto s = robot.moveAlong(r.path); !s) return failed(r.id, s.error().message);
        motion = LinkMotionStatus::kMoving;
        break;
      case LinkRequestKind::kStop:
        robot.stop();
        active_id = 0;
        last_id = r.id;
        motion = LinkMotionStatus::kStopped;
        break;
      case LinkRequestKind::kClearFault:
        if (auto s = robot.clearFault(); !s) return failed(r.id, s.error().message);
        fault.clear();
        last_id = r.id;
        motion = LinkMotionStatus::kIdle;
        break;
      case LinkRequestKind::kToolOpen:
      case LinkRequestKind::kToolClose:
        tool_closed = r.kind == LinkRequestKind::kToolClose;
        last_id = r.id;
        break;
    }
  }

  void failed(uint32_t id, const std::string& why) {
    active_id = 0;
    last_id = id;
    motion = LinkMotionStatus::kFault;
    fault = why;
    log::error("robot-link", why);
  }

  void advance(const RobotStatus& st) {
    if (!st.fault.empty()) {
      if (motion != LinkMotionStatus::kFault) failed(active_id ? active_id : last_id, st.fault);
      return;
    }
    if (motion != LinkMotionStatus::kMoving) return;
    passed = static_cast<uint32_t>(st.waypoints_passed);
    if (st.moving) return;
    last_id = active_id;
    active_id = 0;
    motion = LinkMotionStatus::kDone;
  }

  void publish(const RobotStatus& st) {
    picker_msgs_msg_dds__RobotState_ s{};
    s.header.stamp = dds::nowStamp();
    s.header.frame_id = const_cast<char*>("base");
    s.tcp.header = s.header;
    s.tcp.pose = dds::toMsg(st.base_T_tcp);
    s.last_request_id = last_id;
    s.active_request_id = active_id;
    s.waypoints_passed = passed;
    s.motion_status = static_cast<uint8_t>(motion);
    s.tool_closed = tool_closed;
    s.fault = const_cast<char*>(fault.c_str());
    dds::write(writer, &s, topics.robot_state);
  }

  void serveOnce() {
    auto n = dds::takeEach<picker_msgs_msg_dds__MotionRequest_>(
        reader, [&](const picker_msgs_msg_dds__MotionRequest_& m) { handle(m); });
    if (!n) log::error("robot-link", n.error().message);
    last_status = robot.status();
    advance(last_status);
    if (!silent) publish(last_status);
  }

  // An exception (in the robot's driver or here) loses the request under way: the robot stops and
  // the link reports a fault, which stays until the station clears it. The loop goes on, so the
  // station hears why instead of a silent link.
  void loop() {
    auto next = std::chrono::steady_clock::now();
    while (running) {
      guard.call("the serving loop", [&] { serveOnce(); }, [&](const std::string& text) {
        guard.run("stop", [&] { robot.stop(); });
        if (motion != LinkMotionStatus::kFault || fault != text) failed(active_id ? active_id : last_id, text);
        if (!silent) guard.run("publish", [&] { publish(last_status); });  // the pose last known
      });
      next += std::chrono::microseconds(static_cast<int64_t>(options.period_ms * 1000));
      std::this_thread::sleep_until(next);
    }
  }
};

RobotLinkServer::RobotLinkServer(const RobotLinkServerOptions& options, Robot& robot)
    : impl_(std::make_unique<Impl>(options, robot)) {}

RobotLinkServer::~RobotLinkServer() { stop(); }

Status RobotLinkServer::start() {
  auto& d = *impl_;
  if (auto s = d.robot.connect(); !s) return s;
  auto p = dds::createParticipant(d.options.domain_id, "robot link");
  if (!p) return p.error();
  d.participant = std::move(p.value());
  auto r = dds::createReader(d.participant, &picker_msgs_msg_dds__MotionRequest__desc, d.topics.motion_request,
                             {.reliable = true, .depth = 16});
  if (!r) return r.error();
  d.reader = std::move(r.value());
  auto w = dds::createWriter(d.participant, &picker_msgs_msg_dds__RobotState__desc, d.topics.robot_state,
                             {.reliable = true, .depth = 1, .deadline_ms = d.options.deadline_ms});
  if (!w) return w.error();
  d.writer = std::move(w.value());
  d.running = true;
  d.thread = std::thread([&d] { d.loop(); });
  return success();
}

void RobotLinkServer::stop() {
  impl_->running = false;
  if (impl_->thread.joinable()) impl_->thread.join();
}

void RobotLinkServer::setSilent(bool silent) { impl_->silent = silent; }
uint64_t RobotLinkServer::requestsHandled() const { return impl_->handled; }

}  // namespace picker
