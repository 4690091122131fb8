// Every row of the fault matrix (src/supervisor/fault_matrix.cpp, docs/faults.md), injected through
// the device doubles, or for the PLC and DDS links through the real Modbus server and robot link,
// and checked as the docs say: the state and StopReason within the bound, a fault-log entry, the
// counters consistent, a held part kept, and recovery to Execute with the same supervisor.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <limits>
#include <map>
#include <set>

#include "io/dds/dds_link.hpp"
#include "io/modbus/server.hpp"
#include "motion/dds_robot.hpp"
#include "motion/robot_link_server.hpp"
#include "supervisor/fault_matrix.hpp"
#include "unit/supervisor/fault_matrix_names.hpp"
#include "unit/supervisor/supervisor_fixture.hpp"

namespace picker {
namespace {

// Where a row's fault is injected.
enum class At {
  kReset,     // before Reset
  kScan,      // before Start: the first thing Execute does is a scan
  kMove,      // while the robot moves, before any grasp
  kGrasp,     // before Start, shown by the first grasp
  kGrasping,  // right after the gripper was told to close
  kCarrying,  // while the robot carries a part
  kExecute,   // in Execute, any time
};

StationConfig matrixConfig() {
  StationConfig c = testConfig();
  c.cycle.step_timeout_ms = 2000;
  c.robot.move_timeout_ms = 2000;
  c.gripper.command_timeout_ms = 1000;
  c.perception.timeout_ms = 1000;
  c.camera.capture_timeout_ms = 500;
  c.plc.heartbeat_timeout_ms = 150;
  c.robot.dds.domain_id = 150 + static_cast<int>(::getpid() % 80);
  c.robot.dds.ns = "picker_matrix_" + std::to_string(::getpid());
  c.robot.dds.deadline_ms = 200;
  c.robot.dds.connect_timeout_ms = 300;
  return c;
}

bool isDds(const std::string& id) { return id.rfind("dds.", 0) == 0; }

class FaultMatrix : public SupervisorTest, public ::testing::WithParamInterface<FaultCase> {
 protected:
  // A hung camera blocks its job, and the station runs in wall-clock time (heartbeat, DDS, Modbus):
  // the jobs run on threads, as in pickerd.
  FaultMatrix() { jobs_on_threads_ = true; }
  struct Injection {
    At at;
    std::function<void()> inject;
    std::function<void()> heal;
  };

  // Each tick also beats the PLC heartbeat while `beating_`, and lets a millisecond of wall clock
  // pass: the heartbeat watchdog and the DDS deadline run on it.
  bool run(const std::function<bool()>& pred, int max_ticks = 3000) {
    for (int i = 0; i < max_ticks; ++i) {
      if (beating_) image.setHolding(plc::hr::kPlcHeartbeat, ++beat_);
      sup->tick();
      if (pred()) return true;
      clock_.advance(std::chrono::milliseconds(10));
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return false;
  }
  bool runTo(State s, int max_ticks = 3000) {
    return run([&] { return sup->state() == s; }, max_ticks);
  }
  bool heldPart() { return (status().discrete >> plc::di::kPartInGripper) & 1; }

  void startLinkServer() {
    RobotLinkServerOptions o;
    o.domain_id = config_.robot.dds.domain_id;
    o.ns = config_.robot.dds.ns;
    o.period_ms = 10;
    o.deadline_ms = config_.robot.dds.deadline_ms;
    link_ = std::make_unique<RobotLinkServer>(o, *robot);
    ASSERT_TRUE(link_->start());
  }

  // Another writer on the robot's state topic publishes a state with a NaN pose while the robot's
  // own is silent, so that it is the last one the station takes on its next tick; then the robot
  // publishes good states again, which must not clear the fault.
  void publishMalformedState() {
    if (!peer_writer_) {
      peer_participant_ = std::move(dds::createParticipant(config_.robot.dds.domain_id, "peer").value());
      peer_writer_ = std::move(dds::createWriter(peer_participant_, &picker_msgs_msg_dds__RobotState__desc,
                                                 robotLinkTopics(config_.robot.dds.ns).robot_state,
                                                 {.reliable = true, .depth = 1, .deadline_ms = config_.robot.dds.deadline_ms / 2})
                                   .value());
      std::this_thread::sleep_for(std::chrono::milliseconds(50));  // matched
    }
    link_->setSilent(true);
    std::this_thread::sleep_for(std::chrono::milliseconds(60));
    picker_msgs_msg_dds__RobotState_ s{};
    s.header.frame_id = const_cast<char*>("base");
    s.tcp.header = s.header;
    s.tcp.pose = dds::toMsg(Pose::Identity());
    s.tcp.pose.position.x = std::numeric_limits<double>::quiet_NaN();
    s.fault = const_cast<char*>("");
    ASSERT_TRUE(dds::write(peer_writer_, &s, "robot_state"));
    sup->tick();
    link_->setSilent(false);
  }

  // A connection to the station's Modbus server that sends a frame no Modbus client would.
  bool corruptFrameIsDropped() {
    const uint8_t garbage[] = {0x00, 0x01, 0x13, 0x37, 0x00, 0x06, 0x01, 0x03, 0x00, 0x00, 0x00, 0x01};
    return sentFrameClosesTheConnection(garbage, sizeof garbage);
  }
  // A good request (read one holding register), which the server's fault injection throws in.
  bool requestDropsTheConnection() {
    const uint8_t read[] = {0x00, 0x01, 0x00, 0x00, 0x00, 0x06, 0x01, 0x03, 0x00, 0x00, 0x00, 0x01};
    return sentFrameClosesTheConnection(read, sizeof read);
  }
  bool sentFrameClosesTheConnection(const uint8_t* frame, size_t size) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(server_->port()));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) return false;
    timeval tv{2, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    ::send(fd, frame, size, MSG_NOSIGNAL);
    char b;
    const bool closed = ::recv(fd, &b, 1, 0) == 0;
    ::close(fd);
    return closed;
  }

  std::map<std::string, Injection> injections() {
    return {
        {"camera.connect", {At::kReset, [&] { camera->refuse_connect = true; }, [&] { camera->refuse_connect = false; }}},
        {"camera.timeout", {At::kScan, [&] { camera->hang = true; }, [&] { camera->hang = false; }}},
        {"camera.drop", {At::kScan, [&] { camera->drop_on_capture = true; }, [&] { camera->drop_on_capture = false; }}},
        {"camera.garbage", {At::kScan, [&] { camera->malformed = true; }, [&] { camera->malformed = false; }}},
        {"camera.throw",
         {At::kScan, [&] { camera->throw_on_capture = true; }, [&] { camera->throw_on_capture = false; }}},
        {"perception.throw",
         {At::kScan, [&] { perception->throw_exception = true; }, [&] { perception->throw_exception = false; }}},
        {"robot.connect", {At::kReset, [&] { robot->refuse_connect = true; }, [&] { robot->refuse_connect = false; }}},
        {"robot.timeout", {At::kMove, [&] { robot->never_finish = true; }, [&] { robot->never_finish = false; }}},
        {"robot.drop", {At::kMove, [&] { robot->disconnect(); }, [] {}}},
        {"robot.fault", {At::kMove, [&] { robot->fault = "protective stop"; }, [] {}}},
        {"robot.garbage", {At::kExecute, [&] { robot->nan_pose = true; }, [&] { robot->nan_pose = false; }}},
        {"robot.throw", {At::kExecute, [&] { robot->throw_on_status = true; }, [&] { robot->throw_on_status = false; }}},
        {"robot.part_in_gripper", {At::kCarrying, [&] { robot->disconnect(); }, [] {}}},
        {"gripper.connect", {At::kReset, [&] { gripper->refuse_connect = true; }, [&] { gripper->refuse_connect = false; }}},
        {"gripper.timeout", {At::kGrasp, [&] { gripper->never_finish = true; }, [&] { gripper->never_finish = false; }}},
        {"gripper.drop", {At::kGrasping, [&] { gripper->disconnect(); }, [] {}}},
        {"gripper.throw", {At::kGrasp, [&] { gripper->throw_on_close = true; }, [&] { gripper->throw_on_close = false; }}},
        {"dio.connect", {At::kReset, [&] { dio->refuse_connect = true; }, [&] { dio->refuse_connect = false; }}},
        {"dio.drop", {At::kExecute, [&] { dio->disconnect(); }, [] {}}},
        {"plc.heartbeat", {At::kExecute, [&] { beating_ = false; }, [&] { beating_ = true; }}},
        {"plc.garbage", {At::kExecute, [&] { EXPECT_TRUE(corruptFrameIsDropped()); }, [] {}}},
        {"plc.throw", {At::kExecute, [&] { EXPECT_TRUE(requestDropsTheConnection()); }, [] {}}},
        {"dds.connect", {At::kReset, [] {}, [&] { startLinkServer(); }}},
        {"dds.silence", {At::kExecute, [&] { link_->setSilent(true); }, [&] { link_->setSilent(false); }}},
        {"dds.garbage", {At::kExecute, [&] { publishMalformedState(); }, [] {}}},
        {"dds.throw", {At::kExecute, [&] { robot->throw_on_status = true; }, [&] { robot->throw_on_status = false; }}},
    };
  }

  std::unique_ptr<RobotLinkServer> link_;
  dds::Entity peer_participant_, peer_writer_;
  std::unique_ptr<plc::ModbusServer> server_;
  bool beating_ = true;
  uint16_t beat_ = 0;
};

TEST(FaultMatrixTable, EveryRowHasAnInjectionAndAUniqueId) {
  std::set<std::string> ids;
  for (const auto& f : faultMatrix()) EXPECT_TRUE(ids.insert(f.id).second) << f.id;
  // The injections are listed in the fixture; a row without one fails its own case below.
  EXPECT_GE(ids.size(), 20u);
}

TEST_P(FaultMatrix, ReachesTheDocumentedStateInTimeAndRecovers) {
  const FaultCase& f = GetParam();
  StationConfig c = matrixConfig();
  if (isDds(f.id)) c.robot.backend = RobotBackend::kDds;
  std::unique_ptr<Robot> station_robot;
  if (isDds(f.id)) station_robot = std::make_unique<DdsRobot>(c.robot);
  build(c, std::move(station_robot));
  perception->after = test::FakePerception::parts(3);  // a bin that never empties
  if (f.id == std::string("dds.silence") || f.id == std::string("dds.garbage") || f.id == std::string("dds.throw"))
    startLinkServer();
  if (f.id == std::string("plc.garbage") || f.id == std::string("plc.throw")) {
    PlcConfig p = c.plc;
    p.port = 0;
    if (f.id == std::string("plc.throw")) p.fault_throw_after_requests = 1;
    server_ = std::make_unique<plc::ModbusServer>(p, image, plc::WriteLimits{1, 1});
    ASSERT_TRUE(server_->start());
  }
  auto all = injections();
  ASSERT_TRUE(all.count(f.id)) << "no injection for fault matrix row " << f.id;
  const Injection in = all.at(f.id);

  // Up to the point of injection.
  if (in.at != At::kReset) {
    ASSERT_EQ(sup->command(Command::kReset), CommandResult::kAccepted);
    ASSERT_TRUE(runTo(State::kIdle)) << packml::name(sup->state());
  }
  if (in.at == At::kScan || in.at == At::kGrasp || in.at == At::kReset) in.inject();
  const auto go = in.at == At::kReset ? Command::kReset : Command::kStart;
  ASSERT_EQ(sup->command(go), CommandResult::kAccepted);
  if (in.at == At::kMove) {
    ASSERT_TRUE(run([&] { return sup->state() == State::kExecute && robot->status().moving && gripper->closes == 0; }));
    in.inject();
  } else if (in.at == At::kScan) {
    ASSERT_TRUE(run([&] { return camera->captures >= 1; }));
  } else if (in.at == At::kGrasp) {
    ASSERT_TRUE(run([&] { return gripper->closes >= 1; }));
  } else if (in.at == At::kGrasping) {
    ASSERT_TRUE(run([&] { return gripper->closes == 1; }));
    in.inject();
  } else if (in.at == At::kCarrying) {
    ASSERT_TRUE(run([&] {
      return gripper->status().state == GripperState::kHolding && robot->status().moving && robot->targets.size() >= 4;
    }));
    in.inject();
  } else if (in.at == At::kExecute) {
    ASSERT_TRUE(run([&] { return sup->state() == State::kExecute && robot->targets.size() >= 2; }));
    in.inject();
  }
  const TimePoint t0 = clock_.now();
  const auto wall0 = std::chrono::steady_clock::now();
  const int opens_at_fault = gripper->opens;
  const bool held_at_fault = gripper->status().state == GripperState::kHolding;
  if (in.at == At::kCarrying) {
    ASSERT_TRUE(held_at_fault) << "the part-in-gripper row must hit with a part held";
  }

  // The documented state and reason, within the documented time from the operation that shows the
  // fault (plus the rest of a move or grasp under way, and a few ticks).
  if (f.state == State::kExecute) {
    ASSERT_FALSE(run([&] { return sup->state() != State::kExecute; }, 50)) << packml::name(sup->state());
  } else {
    ASSERT_TRUE(runTo(f.state)) << f.id << ": " << packml::name(sup->state());
  }
  EXPECT_EQ(sup->stopReason(), f.reason) << f.id << ": " << text(sup->stopReason());
  const double slack_ms = 1000;
  const bool wall = f.within == FaultBound::kHeartbeatTimeout || f.within == FaultBound::kRobotDeadline ||
                    f.within == FaultBound::kScanTimeout;
  const double took_ms = wall ? std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall0).count()
                              : toMs(clock_.now() - t0);
  if (f.state != State::kExecute) {
    EXPECT_LE(took_ms, boundMs(f.within, c) + slack_ms) << f.id << " took " << took_ms << " ms";
  }
  if (f.reason != StopReason::kNone) {
    ASSERT_FALSE(sup->faults().entries().empty());
    EXPECT_EQ(sup->faults().entries().back().code, f.reason);
  }
  // Held there: a few more ticks change nothing.
  run([] { return false; }, 20);
  EXPECT_EQ(sup->state(), f.state) << f.id;

  // Nothing dropped: a held part stays held and reported; the counters add up.
  if (held_at_fault) {
    EXPECT_EQ(gripper->opens, opens_at_fault) << f.id << ": the fault released the part";
    EXPECT_TRUE(heldPart()) << f.id << ": PartInGripper not reported";
  }
  const Counters& k = sup->counters();
  const uint32_t settled = k.parts_placed + k.parts_failed + (heldPart() ? 1u : 0u);
  if (f.state == State::kHeld || f.state == State::kExecute) {  // inside a cycle: a grasp under way is open
    EXPECT_GE(k.grasp_attempts, settled) << f.id;
    EXPECT_LE(k.grasp_attempts, settled + 1)
        << f.id << ": placed " << k.parts_placed << ", failed " << k.parts_failed << ", attempts " << k.grasp_attempts;
  } else {
    EXPECT_EQ(settled, k.grasp_attempts)
        << f.id << ": placed " << k.parts_placed << ", failed " << k.parts_failed << ", attempts " << k.grasp_attempts;
  }

  // Recovery: the cause goes, then the documented commands, back to Execute.
  in.heal();
  if (f.state == State::kAborted) {
    ASSERT_EQ(sup->command(Command::kClear), CommandResult::kAccepted);
    ASSERT_TRUE(runTo(State::kStopped)) << f.id << ": " << packml::name(sup->state());
  } else if (f.state == State::kHeld) {
    ASSERT_TRUE(run([&] { return sup->command(Command::kUnhold) == CommandResult::kAccepted; }, 100));
  }
  if (f.state == State::kAborted) {
    if (held_at_fault) {  // the PLC takes the part out first, as the row says
      image.setHolding(plc::hr::kGripperCmd, 1);
      image.setHolding(plc::hr::kGripperSeq, 1);
      ASSERT_TRUE(run([&] { return gripper->status().state == GripperState::kOpen; }));
      const Counters& after = sup->counters();
      EXPECT_EQ(after.parts_placed + after.parts_failed, after.grasp_attempts) << f.id;
    }
    ASSERT_EQ(sup->command(Command::kReset), CommandResult::kAccepted);
    ASSERT_TRUE(runTo(State::kIdle)) << f.id << ": " << packml::name(sup->state()) << ", "
                                     << text(sup->stopReason());
    ASSERT_EQ(sup->command(Command::kStart), CommandResult::kAccepted);
  }
  const uint32_t placed = sup->counters().parts_placed;
  ASSERT_TRUE(run([&] { return sup->counters().parts_placed > placed; })) << f.id << ": no part placed after recovery";
  EXPECT_EQ(sup->state(), State::kExecute);
}

INSTANTIATE_TEST_SUITE_P(Rows, FaultMatrix, ::testing::ValuesIn(faultMatrix()), test::rowName);

}  // namespace
}  // namespace picker
