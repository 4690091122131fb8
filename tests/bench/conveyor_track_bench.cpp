// The moving belt, seen frame by frame: the conveyor's vision on each frame, the tracker over the
// frames, and each bit that went past the camera scored against the simulated belt's truth: one
// confirmed track per bit (no bit lost, none counted twice, no track without a bit), its class as
// voted over the frames, where the track says it lies on the belt, its axis and heading. The time
// per frame says how many frames a second the station can look at.
// usage: bench_conveyor_track [BITS=60] [SEED=9101] [SPEED_MM_S=100] [FRAMES_PER_S=10] [CONFIG=firmware_cfg/conveyor.yaml]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "conveyor/bit_tracker.hpp"
#include "conveyor/conveyor_config.hpp"
#include "conveyor/conveyor_vision.hpp"
#include "sim/conveyor.hpp"

int main(int argc, char** argv) {
  using namespace picker;
  const int bits = argc > 1 ? std::atoi(argv[1]) : 60;
  const uint64_t seed = argc > 2 ? std::strtoull(argv[2], nullptr, 10) : 9101;
  const double speed = argc > 3 ? std::atof(argv[3]) : 100;
  const double fps = argc > 4 ? std::atof(argv[4]) : 10;
  const std::string config_path = argc > 5 ? argv[5] : PICKER_SOURCE_DIR "/firmware_cfg/conveyor.yaml";
  auto config = conveyor::loadConveyorConfig(config_path);
  if (!config) {
    std::fprintf(stderr, "bench_conveyor_track: %s\n", config.error().message.c_str());
    return 1;
  }
  auto vision = conveyor::ConveyorVision::create(config.value());
  if (!vision) {
    std::fprintf(stderr, "bench_conveyor_track: %s\n", vision.error().message.c_str());
    return 1;
  }
  sim::ConveyorCameraOptions camera;
  camera.belt_speed_mm_s = speed;
  // About 12 bits in every 160 mm of belt, as the still images hold, upstream of the view.
  const double stretch = bits * 160.0 / 12;
  const sim::SimBelt belt(seed, bits, -100 - stretch, -100, camera);
  conveyor::TrackerOptions to;
  to.classes = static_cast<int>(config->detector.classes.size());
  conveyor::BitTracker tracker(to);
  const double step = speed / fps, leave_at = to.view_to_mm + 40;
  std::vector<conveyor::Track> finished;
  std::vector<double> frame_ms;
  int frames = 0;
  for (double travel = 0; travel <= stretch + 100 + leave_at + 2 * step; travel += step, ++frames) {
    const auto img = belt.frame(travel, seed * 7777 + static_cast<uint64_t>(frames));
    const auto t0 = std::chrono::steady_clock::now();
    auto found = vision.value()->process(img.bgr);
    if (!found) {
      std::fprintf(stderr, "bench_conveyor_track: %s\n", found.error().message.c_str());
      return 1;
    }
    if (const char* dump = std::getenv("BENCH_DUMP_BIT")) {  // the frame a bit is in the middle of, for a look
      const auto& b = belt.bits()[static_cast<size_t>(std::atoi(dump))];
      if (std::abs(b.belt_mm.x + travel) < step / 2) {
        cv::imwrite("/tmp/bench_bit_frame.png", img.bgr);
        for (const auto& r : found.value())
          std::printf("  frame %d: %s %.2f at %.1f %.1f mm, box %.0f %.0f %.0f %.0f, oriented %d edges %d %s\n", frames,
                      r.class_name.c_str(), r.score, r.position_mm.x, r.position_mm.y, r.box_px.x, r.box_px.y,
                      r.box_px.width, r.box_px.height, r.oriented, r.edges, r.why_not.c_str());
      }
    }
    std::vector<conveyor::Observation> obs;
    for (const auto& b : found.value())
      obs.push_back({b.class_id, b.score, b.position_mm, b.oriented, b.angle_deg, b.heading_deg, b.length_mm, b.width_mm,
                     // the simulated belt runs along the image's x
                     (b.edges & (conveyor::BitResult::kLeft | conveyor::BitResult::kRight)) != 0});
    tracker.update(travel, obs);
    for (auto& t : tracker.dropPassed(travel, leave_at)) finished.push_back(std::move(t));
    frame_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  for (const auto& t : tracker.tracks()) finished.push_back(t);
  // Each confirmed track to the bit nearest where it says the bit lies.
  const auto& truth = belt.bits();
  std::vector<int> tracks_of(truth.size(), 0);
  int stray = 0, right_class = 0, heading_right = 0, oriented = 0, confirmed = 0;
  double pos_sum = 0, pos_max = 0, angle_sum = 0;
  for (const auto& t : finished) {
    if (!t.confirmed) continue;
    ++confirmed;
    int best = -1;
    double best_d = 4;
    for (size_t i = 0; i < truth.size(); ++i) {
      const double d = std::hypot(t.belt_mm.x - truth[i].belt_mm.x, t.belt_mm.y - truth[i].belt_mm.y);
      if (d < best_d) best_d = d, best = static_cast<int>(i);
    }
    if (best < 0) {
      ++stray;
      if (std::getenv("BENCH_VERBOSE"))
        std::printf("  track %d: no bit, at %.1f %.1f, frames %d-%d, hits %d, voted %d (%.2f), best score %.2f\n", t.id,
                    t.belt_mm.x, t.belt_mm.y, t.first_frame, t.last_frame, t.hits, t.classId(), t.classShare(), t.best_score);
      continue;
    }
    const auto& b = truth[static_cast<size_t>(best)];
    if (std::getenv("BENCH_VERBOSE"))
      std::printf("  track %d: bit %d (%s) at %.1f %.1f, off %.2f mm, frames %d-%d, hits %d, voted %d (%.2f)\n", t.id, best,
                  sim::screwdriverBits()[static_cast<size_t>(b.class_id)].name.c_str(), b.belt_mm.x, b.belt_mm.y, best_d,
                  t.first_frame, t.last_frame, t.hits, t.classId(), t.classShare());
    if (++tracks_of[static_cast<size_t>(best)] > 1) continue;  // a second track of one bit: counted below
    right_class += t.classId() == b.class_id;
    pos_sum += best_d;
    pos_max = std::max(pos_max, best_d);
    if (t.oriented) {
      ++oriented;
      double d = std::fmod(std::abs(t.angle_deg - std::fmod(b.heading_deg, 180.0)), 180.0);
      angle_sum += std::min(d, 180 - d);
      double h = std::fmod(std::abs(t.heading_deg - b.heading_deg), 360.0);
      heading_right += std::min(h, 360 - h) < 90;
    }
  }
  if (std::getenv("BENCH_VERBOSE"))
    for (size_t i = 0; i < truth.size(); ++i)
      if (tracks_of[i] == 0) {
        std::printf("  bit %zu (%s) at %.1f %.1f heading %.0f: no track; nearest tracks:", i,
                    sim::screwdriverBits()[static_cast<size_t>(truth[i].class_id)].name.c_str(), truth[i].belt_mm.x,
                    truth[i].belt_mm.y, truth[i].heading_deg);
        for (const auto& t : finished)
          if (std::hypot(t.belt_mm.x - truth[i].belt_mm.x, t.belt_mm.y - truth[i].belt_mm.y) < 40)
            std::printf(" [%d %s at %.1f %.1f hits %d]", t.id, t.confirmed ? "confirmed" : "unconfirmed", t.belt_mm.x,
                        t.belt_mm.y, t.hits);
        std::printf("\n");
      }
  const int n = static_cast<int>(truth.size());
  const int once = static_cast<int>(std::count(tracks_of.begin(), tracks_of.end(), 1));
  const int lost = static_cast<int>(std::count(tracks_of.begin(), tracks_of.end(), 0));
  const int twice = n - once - lost;
  const int tracked = n - lost;
  std::sort(frame_ms.begin(), frame_ms.end());
  std::printf("moving belt: %d bits, seed %llu, %.0f mm/s, %.0f frames/s (%.1f mm a frame), %d frames, %s\n", n,
              static_cast<unsigned long long>(seed), speed, fps, step, frames, config_path.c_str());
  std::printf("  bits tracked once %d, lost %d, tracked twice or more %d; confirmed tracks %d, with no bit %d; "
              "unconfirmed dropped %d\n",
              once, lost, twice, confirmed, stray, tracker.dropped());
  std::printf("  class voted right %d of %d (%.2f %%)\n", right_class, tracked, 100.0 * right_class / std::max(tracked, 1));
  std::printf("  belt position error mean %.2f mm, max %.2f mm\n", pos_sum / std::max(tracked, 1), pos_max);
  std::printf("  oriented %d: angle MAE %.2f deg, heading right %d (%.2f %%)\n", oriented, angle_sum / std::max(oriented, 1),
              heading_right, 100.0 * heading_right / std::max(oriented, 1));
  std::printf("  time per frame (vision + tracker) median %.2f ms, p95 %.2f ms\n", frame_ms[frame_ms.size() / 2],
              frame_ms[std::min(frame_ms.size() - 1, frame_ms.size() * 95 / 100)]);
  return 0;
}
