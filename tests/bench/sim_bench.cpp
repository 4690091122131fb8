// Simulated cell figures: render time per 512x424 frame of a 9-part scene (goal <= 30 ms on this
// 2-core machine) and settle time per scene (separated and stacked).
#include <chrono>
#include <cstdio>

#include "bench_util.hpp"
#include "core/config.hpp"
#include "sim/sim_cell.hpp"

int main(int argc, char** argv) {
  using namespace picker;
  const int scenes = argc > 1 ? std::atoi(argv[1]) : 10;
  auto config = loadStationConfig(PICKER_SOURCE_DIR "/firmware_cfg/station.yaml");
  if (!config) return std::fprintf(stderr, "%s\n", config.error().message.c_str()), 1;
  for (int part = 0; part < static_cast<int>(config->parts.size()); ++part) {
    for (const Scenario scenario : {Scenario::kSeparated, Scenario::kStacked}) {
      std::vector<double> settle_ms, settle_sim_s, render_ms, pen;
      int at_rest = 0;
      for (int s = 0; s < scenes; ++s) {
        sim::SimCell cell(config.value());
        const auto rep = cell.generate(scenario, 9, part, static_cast<uint64_t>(100 + s));
        settle_ms.push_back(rep.settle_wall_ms);
        settle_sim_s.push_back(rep.settle.simulated_s);
        pen.push_back(rep.settle.max_penetration_mm);
        at_rest += rep.settle.at_rest;
        for (int f = 0; f < 10; ++f) {
          const auto t0 = std::chrono::steady_clock::now();
          const auto frame = cell.render(true, static_cast<uint64_t>(f + 1));
          render_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
          (void)frame;
        }
      }
      std::printf("%-14s %-9s render p50 %5.1f ms p95 %5.1f ms | settle p50 %6.0f ms p95 %6.0f ms wall (%.2f s simulated), "
                  "%d/%d at rest, deepest contact %.2f mm\n",
                  config->parts[static_cast<size_t>(part)].name.c_str(), name(scenario), bench::percentile(render_ms, 50),
                  bench::percentile(render_ms, 95), bench::percentile(settle_ms, 50), bench::percentile(settle_ms, 95),
                  bench::percentile(settle_sim_s, 50), at_rest, scenes, bench::percentile(pen, 100));
    }
  }
  return 0;
}
