// Where along a bit the fingers close: in its middle where nothing is near, moved along it away
// from a neighbour a finger would land on, and nowhere where a neighbour lies along its whole length.
#include <gtest/gtest.h>

#include "conveyor/conveyor_line.hpp"

namespace picker::conveyor {
namespace {

Track bit(int id, double x, double y, double heading_deg, double length = 25, double width = 6.4) {
  Track t;
  t.id = id;
  t.belt_mm = {x, y};
  t.confirmed = t.oriented = true;
  t.heading_deg = heading_deg;
  t.angle_deg = std::fmod(heading_deg, 180.0);
  t.length_mm = length;
  t.width_mm = width;
  return t;
}

const motion::Jaws kJaws{16, 8, 3};  // conveyor.yaml's gripper

TEST(GraspOffset, AloneTheFingersCloseOnItsMiddle) {
  const Track t = bit(1, 0, 0, 0);
  const auto s = graspOffset(t, {t}, kJaws, 1.5);
  ASSERT_TRUE(s.has_value());
  EXPECT_DOUBLE_EQ(*s, 0);
  // A neighbour well clear of both fingers changes nothing.
  const auto far = graspOffset(t, {t, bit(2, 0, 25, 0)}, kJaws, 1.5);
  ASSERT_TRUE(far.has_value());
  EXPECT_DOUBLE_EQ(*far, 0);
}

TEST(GraspOffset, ANeighbourUnderOneFingerMovesTheGraspAlongTheBitAwayFromIt) {
  // Beside the bit's back half, 12 mm off its axis: a finger (8 to 11 mm off it) would land on
  // it (8.8 mm to 15.2 mm, x to 0.5 mm) at the middle.
  const Track t = bit(1, 0, 0, 0);
  const Track n = bit(2, -12, 12, 0);
  const auto s = graspOffset(t, {t, n}, kJaws, 1.5);
  ASSERT_TRUE(s.has_value());
  EXPECT_GT(*s, 0.5 + 1.5 + 4 - 0.5);  // the finger's near edge past the neighbour's end and margin
  EXPECT_LE(*s, 12.5 - 4 - 1);          // and wholly on the bit
  // The same with the bit turned round: its heading points the other way, so does the offset.
  const auto back = graspOffset(bit(1, 0, 0, 180), {bit(1, 0, 0, 180), n}, kJaws, 1.5);
  ASSERT_TRUE(back.has_value());
  EXPECT_LT(*back, 0);
}

TEST(GraspOffset, ANeighbourAlongTheWholeBitLeavesNoPlace) {
  const Track t = bit(1, 0, 0, 0);
  EXPECT_FALSE(graspOffset(t, {t, bit(2, 0, 12, 0)}, kJaws, 1.5).has_value());
  // A wider margin turns a close miss into none.
  const Track n = bit(2, 0, 15.5, 0);  // from 12.3 mm: 1.3 mm beyond the finger
  EXPECT_TRUE(graspOffset(t, {t, n}, kJaws, 0.5).has_value());
  EXPECT_FALSE(graspOffset(t, {t, n}, kJaws, 2.0).has_value());
}

}  // namespace
}  // namespace picker::conveyor
