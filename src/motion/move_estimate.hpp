#pragma once
// How long a Cartesian move takes under a trapezoidal profile (translation and rotation share
// one: a rotation of 1 rad counts as kMmPerRad of travel). The simulated robot moves by it; the
// conveyor station's planner estimates a real robot's moves by it from robot.max_speed_mm_s and
// robot.max_accel_mm_s2.
#include <algorithm>
#include <cmath>

#include "core/pose.hpp"

namespace picker::motion {

constexpr double kMmPerRad = 300.0;

inline double travelMm(const Pose& a, const Pose& b) {
  const double lin = (b.translation() - a.translation()).norm();
  const double ang = Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle();
  return std::max(lin, ang * kMmPerRad);
}

inline double profileSeconds(double dist, double v, double a) {
  if (dist <= 0) return 0;
  const double t_acc = v / a;
  const double d_acc = 0.5 * a * t_acc * t_acc;
  if (2 * d_acc >= dist) return 2 * std::sqrt(dist / a);
  return 2 * t_acc + (dist - 2 * d_acc) / v;
}

}  // namespace picker::motion
