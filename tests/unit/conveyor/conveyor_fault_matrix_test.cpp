// Every row of the conveyor station's fault matrix (src/supervisor/fault_matrix.cpp, docs/faults.md)
// injected into the station as pickerd builds it, through doubles around the simulated 2D camera
// and belt drive, and checked as the docs say: the state and StopReason within the bound, a
// fault-log entry, the belt stopped, the counters consistent, and recovery to placing bits again
// with the same supervisor.
#include <atomic>
#include <map>
#include <set>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "conveyor/conveyor_line.hpp"
#include "sim/conveyor_devices.hpp"
#include "supervisor/fault_matrix.hpp"
#include "unit/supervisor/fault_matrix_names.hpp"
#include "unit/conveyor/conveyor_station_fixture.hpp"

namespace picker {

namespace {

using packml::Command;
using packml::State;

void sleepMs(int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

// The simulated camera with faults switched on and off while the station runs.
class FlakyCamera final : public Camera2D {
 public:
  explicit FlakyCamera(std::unique_ptr<Camera2D> inner) : inner_(std::move(inner)) {}
  std::atomic<bool> refuse_connect{false}, drop{false}, hang{false}, malformed{false}, raise{false};
  std::atomic<int> captures{0};

  Status connect() override {
    if (refuse_connect) return Error{"camera: no device answers (test)"};
    dropped_ = false;
    return inner_->connect();
  }
  void disconnect() override { inner_->disconnect(); }
  bool connected() const override { return !dropped_ && inner_->connected(); }
  Expected<ImageFrame> capture() override {
    ++captures;
    while (hang) sleepMs(1);
    if (drop) {
      dropped_ = true;
      inner_->disconnect();
      return Error{"camera: device gone (test)"};
    }
    if (raise) throw std::runtime_error("the camera's driver threw (test)");
    auto f = inner_->capture();
    if (f && malformed) cv::resize(f->bgr, f->bgr, cv::Size(320, 240));
    return f;
  }

 private:
  std::unique_ptr<Camera2D> inner_;
  std::atomic<bool> dropped_{false};
};

// The simulated belt drive likewise. A trip holds until the drive is connected again, as a real
// drive's until its reset.
class FlakyBelt final : public Belt {
 public:
  explicit FlakyBelt(std::unique_ptr<Belt> inner) : inner_(std::move(inner)) {}
  std::atomic<bool> refuse_connect{false}, trip{false}, stall{false}, raise{false};

  Status connect() override {
    if (refuse_connect) return Error{"belt: the drive does not answer (test)"};
    dropped_ = false;
    trip = false;
    return inner_->connect();
  }
  void disconnect() override { inner_->disconnect(); }
  Status run(double v) override {
    if (dropped_) return Error{"belt: not connected"};
    return inner_->run(v);
  }
  BeltStatus status() override {
    if (raise) throw std::runtime_error("the drive's driver threw (test)");
    BeltStatus s = inner_->status();
    if (dropped_) s.connected = s.running = false;
    if (trip) s.fault = "drive tripped: overcurrent (test)";
    if (stall) {
      s.travel_mm = frozen_;
      s.speed_mm_s = 0;
    } else {
      frozen_ = s.travel_mm;
    }
    return s;
  }
  void dropNow() {
    dropped_ = true;
    inner_->disconnect();  // a drive without its controller stops
  }

 private:
  std::unique_ptr<Belt> inner_;
  std::atomic<bool> dropped_{false};
  std::atomic<double> frozen_{0};
};

class ConveyorFaultMatrix : public test::ConveyorStation, public ::testing::WithParamInterface<FaultCase> {
 protected:
  struct Injection {
    bool at_reset;
    std::function<void()> inject, heal;
  };

  // The station with its line's camera and belt behind the doubles.
  void buildWithDoubles() {
    build([&](Station& s) {
      auto cc = conveyor::loadConveyorConfig(config_.source_file, nullptr, static_cast<int>(config_.cycle.place_poses.size()));
      ASSERT_TRUE(cc.ok()) << cc.error().message;
      conveyor_ = cc.value();
      conveyor::LineDevices d;
      auto camera = std::make_unique<FlakyCamera>(std::make_unique<sim::SimCamera2D>(conveyor_.camera_fault, *s.clock, s.conveyor_cell));
      auto belt = std::make_unique<FlakyBelt>(std::make_unique<sim::SimBeltDrive>(conveyor_.belt.fault, *s.clock, s.conveyor_cell));
      camera_ = camera.get();
      belt_ = belt.get();
      d.camera = std::move(camera);
      d.belt = std::move(belt);
      auto vision = conveyor::ConveyorVision::create(conveyor_);
      ASSERT_TRUE(vision.ok()) << vision.error().message;
      d.vision = std::move(vision.value());
      const motion::Jaws jaws{config_.gripper.stroke_mm, config_.gripper.finger_width_mm, config_.gripper.finger_thickness_mm};
      s.devices.line = std::make_unique<conveyor::ConveyorLine>(conveyor_, std::move(d), *s.clock, jaws);
    });
  }

  // A capture left hanging would hold the line's destructor.
  void TearDown() override {
    if (camera_) camera_->hang = false;
    test::ConveyorStation::TearDown();
  }

  std::map<std::string, Injection> injections() {
    FlakyCamera& c = *camera_;
    FlakyBelt& b = *belt_;
    return {
        {"camera2d.connect", {true, [&] { c.refuse_connect = true; }, [&] { c.refuse_connect = false; }}},
        {"camera2d.timeout", {false, [&] { c.hang = true; }, [&] { c.hang = false; }}},
        {"camera2d.drop", {false, [&] { c.drop = true; }, [&] { c.drop = false; }}},
        {"camera2d.garbage", {false, [&] { c.malformed = true; }, [&] { c.malformed = false; }}},
        {"camera2d.throw", {false, [&] { c.raise = true; }, [&] { c.raise = false; }}},
        {"belt.connect", {true, [&] { b.refuse_connect = true; }, [&] { b.refuse_connect = false; }}},
        {"belt.drop", {false, [&] { b.dropNow(); }, [] {}}},
        {"belt.fault", {false, [&] { b.trip = true; }, [] {}}},  // the device check's connect resets it
        {"belt.stall", {false, [&] { b.stall = true; }, [&] { b.stall = false; }}},
        {"belt.throw", {false, [&] { b.raise = true; }, [&] { b.raise = false; }}},
    };
  }

  conveyor::ConveyorConfig conveyor_;
  FlakyCamera* camera_ = nullptr;
  FlakyBelt* belt_ = nullptr;
};

TEST(ConveyorFaultMatrixTable, EveryRowHasAUniqueIdAcrossBothStations) {
  std::set<std::string> ids;
  for (const auto& f : faultMatrix()) ids.insert(f.id);
  for (const auto& f : conveyorFaultMatrix()) EXPECT_TRUE(ids.insert(f.id).second) << f.id;
}

TEST_P(ConveyorFaultMatrix, ReachesTheDocumentedStateInTimeAndRecovers) {
  const FaultCase& f = GetParam();
  edit("  part_count: 6", "  part_count: 12");  // bits left on the belt after the fault
  buildWithDoubles();
  auto all = injections();
  ASSERT_TRUE(all.count(f.id)) << "no injection for fault matrix row " << f.id;
  const Injection in = all.at(f.id);

  // Up to the point of injection: Reset, or a bit placed off the running belt.
  if (in.at_reset) {
    in.inject();
    sup_->command(Command::kReset);
  } else {
    sup_->command(Command::kReset);
    ASSERT_TRUE(reach(State::kIdle, 20)) << packml::name(sup_->state());
    sup_->command(Command::kStart);
    ASSERT_TRUE(run([&] { return sup_->counters().parts_placed >= 1; }, 60)) << packml::name(sup_->state());
    in.inject();
  }
  const TimePoint t0 = station_->clock->now();

  // The documented state and reason, within the bound (station time; a frame, a tick and the
  // rest of a move under way as slack).
  ASSERT_TRUE(reach(f.state, 30)) << f.id << ": " << packml::name(sup_->state());
  EXPECT_EQ(sup_->stopReason(), f.reason) << f.id << ": " << text(sup_->stopReason());
  const double took_ms = toMs(station_->clock->now() - t0);
  EXPECT_LE(took_ms, boundMs(f.within, config_, &conveyor_) + 1500) << f.id << " took " << took_ms << " ms";
  ASSERT_FALSE(sup_->faults().entries().empty());
  EXPECT_EQ(sup_->faults().entries().back().code, f.reason);
  // Held there, the belt standing.
  run([] { return false; }, 0.3);
  EXPECT_EQ(sup_->state(), f.state) << f.id;
  EXPECT_DOUBLE_EQ(cell_->speed(), 0) << f.id << ": the belt runs on";
  const Counters& k = sup_->counters();
  EXPECT_EQ(k.parts_placed + k.parts_failed + (cell_->holding() ? 1u : 0u), k.grasp_attempts) << f.id;

  // Recovery: the cause goes, a held bit is taken out by the PLC, then Clear, Reset, Start.
  in.heal();
  ASSERT_EQ(sup_->command(Command::kClear), plc::CommandResult::kAccepted) << f.id;
  ASSERT_TRUE(reach(State::kStopped, 10)) << f.id << ": " << packml::name(sup_->state());
  if (cell_->holding()) {
    image_.setHolding(plc::hr::kGripperCmd, 1);
    image_.setHolding(plc::hr::kGripperSeq, 1);
    ASSERT_TRUE(run([&] { return !cell_->holding(); }, 10)) << f.id << ": the PLC could not open the gripper";
  }
  ASSERT_EQ(sup_->command(Command::kReset), plc::CommandResult::kAccepted) << f.id;
  ASSERT_TRUE(reach(State::kIdle, 20)) << f.id << ": " << packml::name(sup_->state()) << ", " << text(sup_->stopReason());
  ASSERT_EQ(sup_->command(Command::kStart), plc::CommandResult::kAccepted) << f.id;
  const uint32_t placed = sup_->counters().parts_placed;
  ASSERT_TRUE(run([&] { return sup_->counters().parts_placed > placed; }, 60))
      << f.id << ": no bit placed after recovery, " << packml::name(sup_->state()) << ", " << text(sup_->stopReason());
  EXPECT_EQ(sup_->state(), State::kExecute) << f.id;
}

INSTANTIATE_TEST_SUITE_P(Rows, ConveyorFaultMatrix, ::testing::ValuesIn(conveyorFaultMatrix()), test::rowName);

}  // namespace

}  // namespace picker
