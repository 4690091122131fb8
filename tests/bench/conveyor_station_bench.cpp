// The conveyor station end to end on the simulated belt, as pickerd builds it: RUNS runs of BITS
// bits at SPEED mm/s (0: a stopped belt, the bits under the camera, the seed's case), each run its
// own belt (sim.seed SEED0 + run). Prints grasp success (placed / grasp attempts), picked and sorted
// correctly (into its true class's slot, tip along the slot) per bit on the belt, missed bits and
// the cycle time. The truth is the simulated cell's, read after each run.
//   bench_conveyor_station RUNS SPEED [BITS] [SEED0] [CONFIG] [GAP_MM]
// GAP_MM: the least gap between two bits on the simulated belt (conveyor.sim.min_gap_mm).
// BENCH_VERBOSE=1 prints each wrong or missed bit; BENCH_DEBUG=1 the station's debug log too;
// BENCH_FRAMES=DIR writes each run's first camera frame there.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "bench_util.hpp"
#include "conveyor/conveyor_config.hpp"
#include "core/log.hpp"
#include "services/device_factory.hpp"
#include "sim/conveyor.hpp"

using namespace picker;
namespace fs = std::filesystem;

namespace {

std::string replaced(std::string t, const std::string& from, const std::string& to) {
  const auto at = t.find(from);
  if (at == std::string::npos) {
    std::fprintf(stderr, "bench_conveyor_station: \"%s\" not in the config\n", from.c_str());
    std::exit(1);
  }
  return t.replace(at, from.size(), to);
}

}  // namespace

int main(int argc, char** argv) {
  const int runs = argc > 1 ? std::atoi(argv[1]) : 10;
  const double speed = argc > 2 ? std::atof(argv[2]) : 100;
  const int bits = argc > 3 ? std::atoi(argv[3]) : 12;
  const int seed0 = argc > 4 ? std::atoi(argv[4]) : 5001;
  const std::string source = argc > 5 ? argv[5] : PICKER_SOURCE_DIR "/firmware_cfg/conveyor.yaml";
  const double gap_mm = argc > 6 ? std::atof(argv[6]) : -1;
  if (std::getenv("BENCH_DEBUG")) log::setMinimumLevel(log::Level::kDebug);
  const fs::path dir = fs::temp_directory_path() / ("picker-bench-conveyor-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  fs::copy(fs::path(source).parent_path() / "models", dir / "models",
           fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  fs::copy_file(fs::path(source).parent_path() / "conveyor-calibration.yaml", dir / "conveyor-calibration.yaml",
                fs::copy_options::overwrite_existing);
  std::stringstream ss;
  ss << std::ifstream(source).rdbuf();
  std::string base = ss.str();
  {
    // The belt speed: the first speed_mm_s is the belt's.
    const auto at = base.find("    speed_mm_s: ");
    const auto eol = base.find('\n', at);
    base.replace(at, eol - at, "    speed_mm_s: " + std::to_string(speed));
    if (gap_mm >= 0) base = replaced(base, "  sim:\n", "  sim:\n    min_gap_mm: " + std::to_string(gap_mm) + "\n");
  }
  int attempts = 0, placed = 0, sorted = 0, missed = 0, on_belt = 0, wrong_class = 0, wrong_heading = 0, stray = 0;
  std::vector<double> cycle_s;
  double wall_s = 0;
  for (int r = 0; r < runs; ++r) {
    const std::string path = (dir / "conveyor.yaml").string();
    {
      std::string t = replaced(base, "  part_count: 12", "  part_count: " + std::to_string(bits));
      t = replaced(t, "  seed: 1\n", "  seed: " + std::to_string(seed0 + r) + "\n");
      std::ofstream(path) << t;
    }
    auto config = loadStation(path);
    if (!config) {
      std::fprintf(stderr, "bench_conveyor_station: %s\n", config.error().message.c_str());
      return 1;
    }
    auto cc = conveyor::loadConveyorConfig(path, nullptr, static_cast<int>(config->cycle.place_poses.size()));
    auto station = buildStation(config.value());
    if (!station || !cc) {
      std::fprintf(stderr, "bench_conveyor_station: %s\n", (!cc ? cc.error() : station.error()).message.c_str());
      return 1;
    }
    auto cell = station->conveyor_cell;
    if (const char* frames = std::getenv("BENCH_FRAMES"))  // the camera's first view of each run, to look at
      cv::imwrite(std::string(frames) + "/run" + std::to_string(r) + ".png", cell->render(station->clock->now(), 1).bgr);
    plc::PlcImage image;
    Supervisor sup(config.value(), std::move(station->devices), *station->clock, &image);
    const auto t0 = std::chrono::steady_clock::now();
    const auto tick_until = [&](const std::function<bool()>& done, double seconds) {
      const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
      uint32_t cycles = 0;
      while (std::chrono::steady_clock::now() < end) {
        sup.tick();
        if (sup.counters().cycles != cycles) {
          cycles = sup.counters().cycles;
          cycle_s.push_back(sup.counters().last_cycle_ms / 1000);
        }
        if (done()) return true;
        std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(config->tick_ms));
      }
      return false;
    };
    sup.command(packml::Command::kReset);
    tick_until([&] { return sup.state() == packml::State::kIdle; }, 30);
    sup.command(packml::Command::kStart);
    if (!tick_until([&] { return sup.state() == packml::State::kSuspended || sup.state() == packml::State::kAborted; }, 600))
      std::fprintf(stderr, "run %d: still %s after 600 s\n", r, packml::name(sup.state()));
    if (sup.state() == packml::State::kAborted)
      std::fprintf(stderr, "run %d: aborted: %s\n", r, text(sup.stopReason()));
    wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const Counters& k = sup.counters();
    attempts += static_cast<int>(k.grasp_attempts);
    missed += static_cast<int>(k.bits_missed);
    on_belt += static_cast<int>(cell->bits().size());
    const auto done = cell->placed();
    placed += static_cast<int>(done.size());
    std::vector<int> times(cell->bits().size(), 0);
    for (const auto& p : done) {
      int slot = -1;
      double best = 1e9;
      for (size_t s = 0; s < config->cycle.place_poses.size(); ++s) {
        const double d = (config->cycle.place_poses[s].translation() - p.middle).norm();
        if (d < best) best = d, slot = static_cast<int>(s);
      }
      const Eigen::Vector3d x = config->cycle.place_poses[static_cast<size_t>(slot)].linear().col(0);
      const double slot_deg = std::atan2(x.y(), x.x()) * 180 / 3.14159265358979323846;
      const bool class_ok = slot == cc->sorting.slot_of_class[static_cast<size_t>(p.class_id)];
      const bool heading_ok = std::abs(std::remainder(p.heading_deg - slot_deg, 360.0)) < 10;
      if (++times[static_cast<size_t>(p.bit)] > 1) ++stray;
      wrong_class += !class_ok;
      wrong_heading += class_ok && !heading_ok;
      sorted += class_ok && heading_ok;
      if ((!class_ok || !heading_ok) && std::getenv("BENCH_VERBOSE"))
        std::printf("  run %d bit %d (%s): slot %d, heading %.1f deg\n", r, p.bit,
                    sim::screwdriverBits()[static_cast<size_t>(p.class_id)].name.c_str(), slot, p.heading_deg);
    }
    if (std::getenv("BENCH_VERBOSE"))
      for (size_t i = 0; i < times.size(); ++i)
        if (!times[i]) {
          const auto& b = cell->bits()[i];
          const Eigen::Vector3d at = cc->pick.base_T_belt.inverse() * cell->bitInBase(static_cast<int>(i), station->clock->now());
          std::printf("  run %d bit %zu (%s): not placed, at (%.1f, %.1f) mm on the belt, heading %.1f deg\n", r, i,
                      sim::screwdriverBits()[static_cast<size_t>(b.class_id)].name.c_str(), at.x(), at.y(), b.heading_deg);
        }
    std::printf("run %d (seed %d): %zu bits, placed %zu, attempts %u, missed %u, %s\n", r, seed0 + r, cell->bits().size(),
                done.size(), k.grasp_attempts, k.bits_missed, packml::name(sup.state()));
    std::fflush(stdout);
  }
  fs::remove_all(dir);
  std::printf("\nconveyor station, %d runs x %d bits at %.0f mm/s (seeds %d-%d)%s\n", runs, bits, speed, seed0, seed0 + runs - 1,
              gap_mm >= 0 ? (", bits at least " + std::to_string(gap_mm) + " mm apart").c_str() : "");
  std::printf("bits on the belt            %d\n", on_belt);
  std::printf("grasp success               %.1f %% (%d placed / %d attempts)\n", attempts ? 100.0 * placed / attempts : 0.0, placed, attempts);
  std::printf("picked and sorted correctly %.1f %% (%d: right slot, tip along it)\n", on_belt ? 100.0 * sorted / on_belt : 0.0, sorted);
  std::printf("wrong slot                  %d, wrong heading %d, placed twice %d\n", wrong_class, wrong_heading, stray);
  std::printf("missed (counted, reported)  %d\n", missed);
  std::printf("not placed and not counted  %d\n", on_belt - placed - missed);
  std::printf("cycle time                  mean %.2f s, p95 %.2f s (station clock)\n", bench::mean(cycle_s), bench::percentile(cycle_s, 95));
  std::printf("wall time                   %.0f s\n", wall_s);
  return 0;
}
