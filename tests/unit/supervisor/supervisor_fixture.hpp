#pragma once
// The supervisor against the test doubles of its devices, on a clock the test advances.
#include <gtest/gtest.h>

#include <functional>
#include <thread>

#include "doubles/fake_devices.hpp"
#include "supervisor/supervisor.hpp"

namespace picker {
namespace {
using packml::Command;
using packml::State;
using plc::CommandResult;

StationConfig testConfig() {
  StationConfig c;
  c.parts.push_back(PartConfig{"part", "", Symmetry::kNone, 1.0, {GraspConfig{}}});
  c.cycle.place_poses.push_back(poseFromXyzRpyDeg({0, -400, 200}, {180, 0, 0}));
  c.cycle.max_retries = 2;
  c.cycle.empty_scans_before_suspend = 2;
  c.plc.heartbeat_timeout_ms = 80;
  c.dio.debounce_ms = 0;
  c.dio.inputs = {{"start", 0}, {"stop", 1}, {"reset", 2}, {"estop", 3}};
  c.dio.outputs = {{"ready", 0}, {"running", 1}, {"fault", 2}};
  c.diagnostics.fault_log_size = 4;
  return c;
}

class SupervisorTest : public ::testing::Test {
 protected:
  // `station_robot`, where given, is the robot the supervisor drives (a DDS link to `robot`, say);
  // `robot` is then kept here for the test to serve and script.
  void build(const StationConfig& c = testConfig(), std::unique_ptr<Robot> station_robot = nullptr) {
    config_ = c;
    Devices d;
    auto cam = std::make_unique<test::FakeCamera>();
    auto robot = std::make_unique<test::FakeRobot>(clock_);
    auto gripper = std::make_unique<test::FakeGripper>(clock_);
    auto perception = std::make_unique<test::FakePerception>();
    auto dio = std::make_unique<test::FakeDio>();
    auto archive = std::make_unique<test::FakeArchive>();
    auto bin = std::make_unique<test::FakeBinExchange>();
    this->bin = bin.get();
    d.bin = std::move(bin);
    this->archive = archive.get();
    d.archive = std::move(archive);
    dio->set(3, true);  // E-stop closed
    camera = cam.get();
    this->robot = robot.get();
    this->gripper = gripper.get();
    this->perception = perception.get();
    this->dio = dio.get();
    d.camera = std::move(cam);
    if (station_robot) {
      d.robot = std::move(station_robot);
      served_robot_ = std::move(robot);
    } else {
      d.robot = std::move(robot);
    }
    d.gripper = std::move(gripper);
    d.perception = std::move(perception);
    d.dio = std::move(dio);
    sup = std::make_unique<Supervisor>(config_, std::move(d), clock_, &image, jobs_on_threads_ ? nullptr : &jobs,
                                       manual_wall_ ? &wall_ : nullptr);
  }
  // Ticks (10 ms of station time each) until the predicate holds; false after max ticks. The jobs
  // a tick posts (device check, scan) run right after it, unless they run on threads.
  bool tickUntil(const std::function<bool()>& pred, int max_ticks = 5000) {
    for (int i = 0; i < max_ticks; ++i) {
      sup->tick();
      jobs.runAll();
      if (pred()) return true;
      clock_.advance(std::chrono::milliseconds(10));
      if (jobs_on_threads_ && i % 10 == 0) std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    return false;
  }
  bool reach(State s, int max_ticks = 5000) {
    return tickUntil([&] { return sup->state() == s; }, max_ticks);
  }
  void toIdle() {
    ASSERT_EQ(sup->command(Command::kReset), CommandResult::kAccepted);
    ASSERT_TRUE(reach(State::kIdle)) << packml::name(sup->state());
  }
  // The PLC's way: CntrlCmd, CmdSeq (and UnitMode) in one write.
  void plcCommand(int cmd, int mode = 1) {
    image.setHolding(plc::hr::kCntrlCmd, static_cast<uint16_t>(cmd));
    image.setHolding(plc::hr::kUnitMode, static_cast<uint16_t>(mode));
    image.setHolding(plc::hr::kCmdSeq, ++seq_);
  }
  plc::StatusImage status() { return image.takeStatus(); }

  ManualClock clock_;
  plc::PlcImage image;
  StationConfig config_;
  std::unique_ptr<Supervisor> sup;
  // After `sup`: jobs never run are dropped first, so the supervisor's wait for them ends.
  test::ManualExecutor jobs;
  bool jobs_on_threads_ = false;  // a test whose devices block (a hung camera) needs threads
  // The PLC's heartbeat and the DIO debounce run on the wall clock: the steady clock, or `wall_`
  // where a test moves it itself.
  bool manual_wall_ = false;
  ManualClock wall_;
  test::FakeCamera* camera = nullptr;
  test::FakeRobot* robot = nullptr;
  std::unique_ptr<test::FakeRobot> served_robot_;
  test::FakeGripper* gripper = nullptr;
  test::FakePerception* perception = nullptr;
  test::FakeDio* dio = nullptr;
  test::FakeArchive* archive = nullptr;
  test::FakeBinExchange* bin = nullptr;
  uint16_t seq_ = 0;
};

}  // namespace
}  // namespace picker
