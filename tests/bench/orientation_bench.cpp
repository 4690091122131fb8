// The orientation stage against the simulated conveyor's truth, as the seed measured it (its
// Table 4): 30 samples at each of 0, 45, 90 and 125 deg, the angle's MAE and RMSE, and beyond
// the seed the heading (tip vs shank). Each sample is one bit of a class in turn at a random
// place, heading the angle or the angle + 180; the detection box is the truth's upright box (the
// detector is measured on its own).
// usage: bench_orientation [SAMPLES=30] [SEED=1] [SPEED_MM_S=0]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "conveyor/bit_orientation.hpp"
#include "sim/conveyor.hpp"

int main(int argc, char** argv) {
  using namespace picker;
  const int samples = argc > 1 ? std::atoi(argv[1]) : 30;
  const uint64_t seed = argc > 2 ? std::strtoull(argv[2], nullptr, 10) : 1;
  const double speed = argc > 3 ? std::atof(argv[3]) : 0;
  const double targets[] = {0, 45, 90, 125};
  double all_abs = 0, all_sq = 0;
  int all_n = 0, heading_ok = 0, missing = 0;
  std::vector<double> times;
  std::printf("orientation: %d samples per angle, seed %llu, belt %.0f mm/s, 640 x 480, 4 px/mm\n", samples,
              static_cast<unsigned long long>(seed), speed);
  std::printf("  target   MAE (deg)  RMSE (deg)  max (deg)  heading right\n");
  for (double target : targets) {
    double sum_abs = 0, sum_sq = 0, worst = 0;
    int n = 0, right = 0;
    for (int i = 0; i < samples; ++i) {
      sim::ConveyorCameraOptions o;
      o.belt_speed_mm_s = speed;
      o.fixed_class = i % static_cast<int>(sim::screwdriverBits().size());
      o.fixed_heading_deg = target + ((i / 12) % 2 ? 180 : 0) + (i % 2 ? 180 : 0);
      const auto img = sim::renderConveyorImage(seed * 100000 + static_cast<uint64_t>(target) * 1000 + static_cast<uint64_t>(i), 1, o);
      if (img.bits.empty()) continue;
      const auto& t = img.bits[0];
      const auto r = conveyor::orientBit(img.bgr, t.box_px);
      times.push_back(r.elapsed_ms);
      if (!r.found) {
        ++missing;
        continue;
      }
      double d = std::fmod(std::abs(r.angle_deg - t.angle_deg), 180.0);
      d = std::min(d, 180 - d);
      double dh = std::fmod(std::abs(r.heading_deg - t.heading_deg), 360.0);
      dh = std::min(dh, 360 - dh);
      sum_abs += d;
      sum_sq += d * d;
      worst = std::max(worst, d);
      right += dh < 90;
      ++n;
    }
    std::printf("  %6.0f   %9.2f  %10.2f  %9.2f  %d / %d\n", target, sum_abs / std::max(n, 1), std::sqrt(sum_sq / std::max(n, 1)),
                worst, right, n);
    all_abs += sum_abs;
    all_sq += sum_sq;
    all_n += n;
    heading_ok += right;
  }
  std::sort(times.begin(), times.end());
  std::printf("  all      %9.2f  %10.2f             %d / %d (%.1f %%)\n", all_abs / std::max(all_n, 1),
              std::sqrt(all_sq / std::max(all_n, 1)), heading_ok, all_n, 100.0 * heading_ok / std::max(all_n, 1));
  std::printf("  not found %d; time per bit median %.2f ms, max %.2f ms\n", missing, times.empty() ? 0 : times[times.size() / 2],
              times.empty() ? 0 : times.back());
  return 0;
}
