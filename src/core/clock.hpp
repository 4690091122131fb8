#pragma once
// One clock for the whole cell. The simulated cell runs on a scaled clock so the demo finishes
// quickly while every device and counter reports realistic (simulated) durations.
#include <atomic>
#include <chrono>
#include <mutex>

namespace picker {

using Duration = std::chrono::nanoseconds;
using TimePoint = std::chrono::time_point<std::chrono::steady_clock, Duration>;

class Clock {
 public:
  virtual ~Clock() = default;
  virtual TimePoint now() const = 0;
  // Real seconds per clock second is 1/scale; real devices use 1.
  virtual double scale() const = 0;
};

class SteadyClock final : public Clock {
 public:
  TimePoint now() const override { return std::chrono::steady_clock::now(); }
  double scale() const override { return 1.0; }
};

// Runs `scale` times faster than the steady clock, starting at construction.
class ScaledClock final : public Clock {
 public:
  explicit ScaledClock(double scale)
      : scale_(scale), origin_(std::chrono::steady_clock::now()) {}
  TimePoint now() const override {
    const auto real = std::chrono::steady_clock::now() - origin_;
    return origin_ + std::chrono::duration_cast<Duration>(real * scale_);
  }
  double scale() const override { return scale_; }

 private:
  double scale_;
  std::chrono::steady_clock::time_point origin_;
};

// Moves only when told: for unit tests of timing-dependent logic.
class ManualClock final : public Clock {
 public:
  TimePoint now() const override { return TimePoint(Duration(t_.load())); }
  double scale() const override { return 1.0; }
  void advance(Duration d) { t_ += d.count(); }

 private:
  std::atomic<int64_t> t_{1'000'000'000};
};

inline double toMs(Duration d) { return std::chrono::duration<double, std::milli>(d).count(); }
inline double toS(Duration d) { return std::chrono::duration<double>(d).count(); }
inline Duration fromMs(double ms) {
  return std::chrono::duration_cast<Duration>(std::chrono::duration<double, std::milli>(ms));
}

}  // namespace picker
