#pragma once
// Where a robot following a Path is at a time, under trapezoidal speed profiles: each segment
// accelerates and brakes at its point's share of the limits, and the TCP passes a blended point
// no faster than a turn of the blend's radius allows (centripetal acceleration within the limit;
// a turn back on itself stops). The simulated robot moves by it; the conveyor planner estimates
// moves by it. Positions follow the polyline: a real controller's rounded corner leaves it by at
// most the blend.
#include <cstddef>
#include <vector>

#include "core/pose.hpp"
#include "motion/path.hpp"

namespace picker::motion {

struct Limits {
  double speed_mm_s = 1000.0;
  double accel_mm_s2 = 2000.0;
};

class PathProfile {
 public:
  // At rest at `at`.
  explicit PathProfile(const Pose& at = Pose::Identity());
  PathProfile(const Pose& from, const Path& path, const Limits& limits);

  double durationS() const { return duration_s_; }

  struct Sample {
    Pose pose;
    size_t passed = 0;  // points reached so far; points() once the path is done
  };
  Sample at(double t_s) const;
  // The speed along the path (mm/s of travel) with which the TCP passes point i (0 at the last).
  double speedAtPoint(size_t i) const;

 private:
  struct Segment {
    Pose from, to;
    double length = 0;           // travel, mm (rotation counted as motion::kMmPerRad per rad)
    double v_in = 0, v_out = 0;  // speed at the start and at the end
    double v_peak = 0, accel = 0;
    double t_start = 0, t_acc = 0, t_cruise = 0, t_dec = 0;
  };
  static double distanceAt(const Segment& s, double t);

  Pose rest_;
  std::vector<Segment> segments_;
  double duration_s_ = 0;
};

}  // namespace picker::motion
