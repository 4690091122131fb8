#pragma once
// What the simulated gripper closes on: the bin cell's parts or the conveyor's bits; and what the
// simulated robot's tool pushes.
#include <string>
#include <vector>

#include "core/clock.hpp"
#include "core/pose.hpp"

namespace picker::sim {

enum class GraspOutcome { kHolding, kNoPart, kCollision, kPinned, kOffCentre, kTwoParts };
const char* name(GraspOutcome o);

struct GraspReport {
  GraspOutcome outcome = GraspOutcome::kNoPart;
  int part = -1;  // the part between the fingers, or hit
  std::string detail;
};

class GraspWorld {
 public:
  virtual ~GraspWorld() = default;
  // The fingers meet at `at`, at base_T_tcp (z: approach, x: closing axis), having descended
  // along z from approach_mm back.
  virtual GraspReport close(const Pose& base_T_tcp, double approach_mm, TimePoint at) = 0;
  virtual void release(const Pose& base_T_tcp) = 0;  // the held part is placed there
  virtual bool holding() const = 0;
};

// What a simulated robot's tool moves on a path meant to touch parts (motion::Path::contact).
class ContactWorld {
 public:
  virtual ~ContactWorld() = default;
  // The TCP went through base_T_tcp in order, straight from each to the next, at speed_mm_s.
  virtual void pushed(const std::vector<Pose>& base_T_tcp, double speed_mm_s) = 0;
};

}  // namespace picker::sim
