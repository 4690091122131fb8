#pragma once
// The simulated conveyor cell: a belt carrying screwdriver bits past a fixed top-down camera, run
// at a set speed with an encoder, and a parallel gripper whose grasps on the moving bits succeed
// or fail for geometric reasons (the jaws around the bit, square to it, at its height, when the
// fingers meet). Shared by the sim 2D camera, belt and gripper; thread-safe. The station never
// reads its truth: benches and tests do.
#include <mutex>
#include <optional>
#include <vector>

#include "core/clock.hpp"
#include "core/pose.hpp"
#include "motion/jaw_footprint.hpp"
#include "sim/conveyor.hpp"
#include "sim/grasp_world.hpp"

namespace picker::sim {

struct ConveyorCellOptions {
  uint64_t seed = 1;
  int bits = 12;
  double pitch_mm = 120;  // belt per bit: one lies somewhere in each pitch (a feeder's dosing)
  // The bits lie under the camera from the start (a stopped belt, the seed's case), not upstream.
  bool in_view = false;
  std::vector<BeltBit> layout;  // where not empty: these bits, not `bits` drawn from the seed
  ConveyorCameraOptions camera;
  // The belt frame in the robot's base frame: origin under the image's centre on the belt's
  // surface, x along the travel, y across (the image's up), z up.
  Pose base_T_belt = Pose::Identity();
  motion::Jaws jaws;                 // the gripper's fingers: where they land and what they sweep
  double max_square_error_deg = 12;  // the closing axis against the bit's cross direction
  double grip_margin_mm = 2;        // the jaws hold this far inside the bit's ends
};

struct PlacedBit {
  int bit = -1;  // index into bits()
  int class_id = 0;
  Pose base_T_tcp = Pose::Identity();  // where the gripper let it go
  double heading_deg = 0;              // its shank-to-tip direction then, about the base z
  Eigen::Vector3d middle = Eigen::Vector3d::Zero();  // where its middle came to lie, base frame
};

class ConveyorCell final : public GraspWorld {
 public:
  ConveyorCell(const ConveyorCellOptions& options, const Clock& clock);

  // A new belt of bits from `seed`, the encoder at 0 and the belt stopped.
  void load(uint64_t seed);

  // The drive: from `at` on, the belt moves at `speed_mm_s`.
  void run(double speed_mm_s);
  double travel(TimePoint at) const;
  double speed() const;

  // The camera's view at `at` (blurred by the belt's speed over the exposure).
  ConveyorImage render(TimePoint at, uint64_t frame_seed) const;

  GraspReport close(const Pose& base_T_tcp, double approach_mm, TimePoint at) override;
  void release(const Pose& base_T_tcp) override;
  bool holding() const override;

  // Truth, for benches and tests only.
  const std::vector<BeltBit>& bits() const { return belt_.bits(); }
  std::vector<bool> onBelt() const;
  std::vector<PlacedBit> placed() const;
  Eigen::Vector3d bitInBase(int bit, TimePoint at) const;  // its centre on the belt's surface
  const ConveyorCellOptions& options() const { return o_; }

 private:
  double travelLocked(TimePoint at) const;
  ConveyorCellOptions o_;
  const Clock& clock_;
  mutable std::mutex mutex_;
  SimBelt belt_;
  std::vector<bool> on_belt_;
  std::vector<PlacedBit> placed_;
  int held_ = -1;
  Pose held_at_ = Pose::Identity();  // the TCP when it closed on the held bit
  double held_along_ = 0;            // the TCP from the bit's middle towards its tip then
  double speed_ = 0;
  double travel_at_change_ = 0;
  TimePoint changed_at_{};
};

}  // namespace picker::sim
