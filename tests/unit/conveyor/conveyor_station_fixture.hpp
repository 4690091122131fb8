#pragma once
// The conveyor station as pickerd builds it from firmware_cfg/conveyor.yaml, ticked in wall time
// on the simulated cell; a test may swap the line's devices for doubles before the supervisor is
// made. Shared by the station's behaviour tests and its fault matrix.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <thread>

#include "conveyor/conveyor_config.hpp"
#include "core/log.hpp"
#include "io/modbus/register_map.hpp"
#include "io/modbus/word_codec.hpp"
#include "services/device_factory.hpp"
#include "supervisor/supervisor.hpp"

namespace picker::test {

namespace fs = std::filesystem;
using packml::Command;
using packml::State;

inline const std::string kCfgDir = PICKER_SOURCE_DIR "/firmware_cfg";

inline std::string readFile(const std::string& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class ConveyorStation : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("picker-conveyor-station-" + std::to_string(::getpid()) + "-" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    text_ = readFile(kCfgDir + "/conveyor.yaml");
    edit("model: models/", "model: " + kCfgDir + "/models/");
    edit("model: models/", "model: " + kCfgDir + "/models/");
    edit("calibration_file: conveyor-calibration.yaml", "calibration_file: " + kCfgDir + "/conveyor-calibration.yaml");
    edit("  time_scale: 1", "  time_scale: 2");
    edit("  part_count: 12", "  part_count: 6");
    edit("  empty_belt_s: 5", "  empty_belt_s: 3");
  }
  void TearDown() override {
    sup_.reset();
    station_.reset();
    fs::remove_all(dir_);
  }
  void edit(const std::string& from, const std::string& to) {
    const auto at = text_.find(from);
    ASSERT_NE(at, std::string::npos) << from;
    text_.replace(at, from.size(), to);
  }
  std::string write() {
    const std::string p = (dir_ / "conveyor.yaml").string();
    std::ofstream(p) << text_;
    return p;
  }
  // `adjust` may change the station (its devices) before the supervisor takes them.
  void build(const std::function<void(Station&)>& adjust = {}) {
    if (std::getenv("PICKER_TEST_VERBOSE")) log::setMinimumLevel(log::Level::kDebug);
    auto config = loadStation(write());
    ASSERT_TRUE(config.ok()) << config.error().message;
    config_ = config.value();
    auto station = buildStation(config_);
    ASSERT_TRUE(station.ok()) << station.error().message;
    station_ = std::make_unique<Station>(std::move(station.value()));
    cell_ = station_->conveyor_cell;
    if (adjust) adjust(*station_);
    sup_ = std::make_unique<Supervisor>(config_, std::move(station_->devices), *station_->clock, &image_);
  }
  // Ticks at the configured period until `done` or `seconds` of wall time.
  bool run(const std::function<bool()>& done, double seconds) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < end) {
      sup_->tick();
      if (done()) return true;
      std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(config_.tick_ms));
    }
    return false;
  }
  bool reach(State s, double seconds) {
    return run([&] { return sup_->state() == s; }, seconds);
  }
  Pose o_T_belt() const { return cell_->options().base_T_belt; }
  std::array<uint16_t, plc::ir::kCount> inputs() { return image_.takeStatus().input; }
  // Runs the belt until the station suspends for want of bits.
  void pickAll() {
    sup_->command(Command::kReset);
    ASSERT_TRUE(reach(State::kIdle, 20)) << packml::name(sup_->state());
    sup_->command(Command::kStart);
    ASSERT_TRUE(reach(State::kSuspended, 120)) << packml::name(sup_->state()) << ", placed " << sup_->counters().parts_placed;
    EXPECT_EQ(sup_->stopReason(), StopReason::kBeltEmpty);
  }
  // Every bit on the belt placed once, in its class's slot, tip along the slot's x.
  void expectAllSorted() {
    auto cc = conveyor::loadConveyorConfig(config_.source_file, nullptr, static_cast<int>(config_.cycle.place_poses.size()));
    ASSERT_TRUE(cc.ok());
    const auto placed = cell_->placed();
    EXPECT_EQ(placed.size(), cell_->bits().size());
    std::vector<int> times(cell_->bits().size(), 0);
    for (const auto& p : placed) {
      ++times[static_cast<size_t>(p.bit)];
      int slot = -1;
      double best = 1e9;
      for (size_t s = 0; s < config_.cycle.place_poses.size(); ++s) {
        const double d = (config_.cycle.place_poses[s].translation() - p.middle).norm();
        if (d < best) best = d, slot = static_cast<int>(s);
      }
      // Its middle on the slot's point, within what the fingers' landing on a moving bit allows.
      EXPECT_LT(best, 3.0) << "bit " << p.bit;
      EXPECT_EQ(slot, cc->sorting.slot_of_class[static_cast<size_t>(p.class_id)]) << "bit " << p.bit;
      const Eigen::Vector3d x = config_.cycle.place_poses[static_cast<size_t>(slot)].linear().col(0);
      const double slot_deg = std::atan2(x.y(), x.x()) * 180 / 3.14159265358979323846;
      EXPECT_LT(std::abs(std::remainder(p.heading_deg - slot_deg, 360.0)), 3.0) << "bit " << p.bit << " heading " << p.heading_deg;
    }
    for (size_t i = 0; i < times.size(); ++i) EXPECT_EQ(times[i], 1) << "bit " << i;
  }

  fs::path dir_;
  std::string text_;
  StationConfig config_;
  std::unique_ptr<Station> station_;
  std::shared_ptr<sim::ConveyorCell> cell_;
  plc::PlcImage image_;
  std::unique_ptr<Supervisor> sup_;
};

}  // namespace picker::test
