#pragma once
// A robot path: the TCP goes through the points in order and stops at the last one only. At every
// point before it, the robot may leave the polyline within `blend_mm` of the point to keep its
// speed (a zone, or blend radius, as robot controllers call it); 0 stops at every point. The
// blend is never more than half of either segment at the point, so the last half of each segment
// (the final part of an approach, say) is always travelled on the straight line.
#include <vector>

#include "core/pose.hpp"

namespace picker::motion {

struct PathPoint {
  Pose pose = Pose::Identity();  // TCP in the robot base frame, millimetres
  double speed_fraction = 1.0;   // (0, 1] of the speed and acceleration limits, on the way to this point
};

struct Path {
  std::vector<PathPoint> points;
  double blend_mm = 0.0;
  // The tool is meant to touch parts on this path (a push): a controller runs it with its contact
  // settings, and the simulated cell moves the parts the tool goes through.
  bool contact = false;

  static Path to(const Pose& pose, double speed_fraction) { return Path{{{pose, speed_fraction}}, 0.0}; }
};

// The pose `mm` straight up (base z) from `p`: lifts, and the points above grasps and place poses.
inline Pose liftedBy(const Pose& p, double mm) {
  Pose out = p;
  out.translation().z() += mm;
  return out;
}

}  // namespace picker::motion
