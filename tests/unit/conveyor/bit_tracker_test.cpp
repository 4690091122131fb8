// Following bits along the moving belt: one id per bit, the class voted over frames, sightings the
// camera does not confirm dropped, and bits that go by unpicked handed back for the count.
#include "conveyor/bit_tracker.hpp"

#include <gtest/gtest.h>

namespace picker::conveyor {
namespace {

Observation seen(int cls, double x, double y, float score = 0.9f) {
  Observation o;
  o.class_id = cls;
  o.score = score;
  o.position_mm = {x, y};
  o.oriented = true;
  o.angle_deg = 30;
  o.heading_deg = 210;
  return o;
}

TEST(BitTracker, OneBitAcrossTheViewKeepsOneIdAndVotesItsClass) {
  BitTracker t({});
  // 100 mm/s, a frame every 100 ms: 10 mm of travel between frames; it enters at -75 mm.
  for (int f = 0; f < 15; ++f) {
    const double travel = 10.0 * f;
    const int cls = (f == 3 || f == 7) ? 9 : 4;  // misclassified twice
    t.update(travel, {seen(cls, -75 + travel + 0.3 * ((f % 3) - 1), 12.0)});
    ASSERT_EQ(t.tracks().size(), 1u) << "frame " << f;
  }
  const Track& k = t.tracks()[0];
  EXPECT_EQ(k.id, 1);
  EXPECT_EQ(k.hits, 15);
  EXPECT_TRUE(k.confirmed);
  EXPECT_EQ(k.classId(), 4);
  EXPECT_NEAR(k.classShare(), 13.0 / 15, 1e-9);
  EXPECT_NEAR(k.belt_mm.x, -75, 0.2);
  EXPECT_NEAR(k.belt_mm.y, 12, 1e-9);
  // Where it will be when the encoder has gone on to 300 mm.
  EXPECT_NEAR(t.worldAt(k, 300).x, 225, 0.2);
  EXPECT_NEAR(t.alongAt(k, 300), 225, 0.2);
}

TEST(BitTracker, NeighboursKeepTheirOwnIds) {
  BitTracker t({});
  for (int f = 0; f < 6; ++f) {
    const double travel = 12.0 * f;
    // 8 mm apart across the belt, more than the 6 mm gate; seen in either order.
    std::vector<Observation> obs{seen(1, -60 + travel, 0), seen(2, -60 + travel, 8)};
    if (f % 2) std::swap(obs[0], obs[1]);
    t.update(travel, obs);
  }
  ASSERT_EQ(t.tracks().size(), 2u);
  for (const auto& k : t.tracks()) {
    EXPECT_EQ(k.hits, 6);
    EXPECT_EQ(k.classId(), k.belt_mm.y < 4 ? 1 : 2);
  }
}

TEST(BitTracker, TwoSightingsOfOneBitInAFrameMakeOneTrack) {
  BitTracker t({});
  for (int f = 0; f < 4; ++f) {
    const double travel = 10.0 * f;
    t.update(travel, {seen(6, -50 + travel, 3), seen(6, -50 + travel + 0.8, 3.4, 0.5f)});
  }
  ASSERT_EQ(t.tracks().size(), 1u);
  EXPECT_EQ(t.tracks()[0].hits, 4);
}

TEST(BitTracker, ASightingNeverSeenAgainIsDropped) {
  TrackerOptions o;
  o.max_misses = 3;
  BitTracker t(o);
  t.update(0, {seen(3, 0, 0)});  // in the middle of the view, once
  for (int f = 1; f <= 2; ++f) t.update(5.0 * f, {});
  ASSERT_EQ(t.tracks().size(), 1u);  // two misses: not yet
  t.update(15, {});
  EXPECT_TRUE(t.tracks().empty());
  EXPECT_EQ(t.dropped(), 1);
}

// On a standing belt: a bit taken away by hand is not waited for.
TEST(BitTracker, AConfirmedBitNoLongerSeenInTheViewHasGone) {
  TrackerOptions o;
  o.vanish_misses = 5;
  BitTracker t(o);
  for (int f = 0; f < 3; ++f) t.update(0, {seen(3, 0, 0), seen(5, 30, 20)});
  ASSERT_EQ(t.tracks().size(), 2u);
  for (int f = 0; f < 4; ++f) t.update(0, {seen(5, 30, 20)});
  ASSERT_EQ(t.tracks().size(), 2u);  // four frames without it: not yet
  t.update(0, {seen(5, 30, 20)});
  ASSERT_EQ(t.tracks().size(), 1u);
  EXPECT_EQ(t.tracks()[0].classId(), 5);
  EXPECT_EQ(t.vanished(), 1);
  EXPECT_EQ(t.dropped(), 0);
}

// On a moving belt an unseen bit goes on: it is counted when it passes, never dropped on the way.
TEST(BitTracker, OnAMovingBeltAConfirmedBitUnseenDoesNotVanish) {
  TrackerOptions o;
  o.vanish_misses = 5;
  BitTracker t(o);
  for (int f = 0; f < 3; ++f) t.update(2.0 * f, {seen(3, -60 + 2.0 * f, 0)});
  for (int f = 3; f < 30; ++f) t.update(2.0 * f, {});  // 2 mm a frame: still in view at the end
  ASSERT_EQ(t.tracks().size(), 1u);
  EXPECT_EQ(t.vanished(), 0);
}

TEST(BitTracker, OnAStandingBeltASightingNearTheViewsEndIsDroppedToo) {
  TrackerOptions o;
  o.max_misses = 3;
  BitTracker t(o);
  t.update(0, {seen(3, 75, 0)});  // within the margin of the view's end (80 mm), once
  for (int f = 1; f <= 3; ++f) t.update(0, {});
  EXPECT_TRUE(t.tracks().empty());
  EXPECT_EQ(t.dropped(), 1);
}

TEST(BitTracker, ABitNearTheViewsEndIsNotMissedThere) {
  BitTracker t({});
  t.update(0, {seen(3, 30, 0)});
  t.update(10, {seen(3, 40, 0)});
  for (int f = 2; f <= 8; ++f) t.update(10.0 * f, {});  // unseen at 50 to 120 mm
  ASSERT_EQ(t.tracks().size(), 1u);
  // Missed at 50 and 60 mm only: from 70 mm on it is within the margin of the view's end (80) or past it.
  EXPECT_EQ(t.tracks()[0].misses, 2);
}

TEST(BitTracker, NoNewBitNearTheViewsDownstreamEnd) {
  BitTracker t({});
  t.update(0, {});
  t.update(200, {seen(3, 45, 0)});  // 80 - 40 = 40 mm and on: a piece of a bit leaving
  EXPECT_TRUE(t.tracks().empty());
  t.update(210, {seen(3, 35, 20)});
  EXPECT_EQ(t.tracks().size(), 1u);
}

TEST(BitTracker, ACutOffSightingIsNotUsed) {
  BitTracker t({});
  auto edge = seen(2, -70, 0);
  edge.clipped = true;  // its box at the frame's edge: the centre is the visible part's
  t.update(0, {edge});
  EXPECT_TRUE(t.tracks().empty());
  t.update(10, {seen(2, -45, 0)});
  auto late = seen(7, -35, 0, 0.99f);
  late.clipped = true;
  t.update(20, {late});
  ASSERT_EQ(t.tracks().size(), 1u);
  EXPECT_EQ(t.tracks()[0].hits, 1);
  EXPECT_EQ(t.tracks()[0].classId(), 2);
}

TEST(BitTracker, TheBestSightingGivesTheAxisAndHeading) {
  BitTracker t({});
  auto a = seen(5, 0, 0, 0.6f);
  a.angle_deg = 31;
  a.heading_deg = 211;
  auto b = seen(5, 10, 0, 0.95f);
  b.angle_deg = 29.5;
  b.heading_deg = 209.5;
  auto c = seen(5, 20, 0, 0.7f);
  c.oriented = false;
  t.update(0, {a});
  t.update(10, {b});
  t.update(20, {c});
  ASSERT_EQ(t.tracks().size(), 1u);
  EXPECT_DOUBLE_EQ(t.tracks()[0].angle_deg, 29.5);
  EXPECT_DOUBLE_EQ(t.tracks()[0].heading_deg, 209.5);
}

TEST(BitTracker, BitsPastTheWindowComeBackForTheCount) {
  BitTracker t({});
  t.update(0, {seen(1, -50, 0), seen(2, -20, 30)});
  t.update(10, {seen(1, -40, 0), seen(2, -10, 30)});
  const int first = t.tracks()[0].id;
  EXPECT_TRUE(t.markPicked(first));
  EXPECT_FALSE(t.markPicked(first));
  // The window ends at 200 mm; at travel 215 the second bit (belt -20) is at 195, at 225 past it.
  EXPECT_TRUE(t.dropPassed(215, 200).empty());
  const auto passed = t.dropPassed(225, 200);
  ASSERT_EQ(passed.size(), 1u);
  EXPECT_TRUE(passed[0].confirmed);
  EXPECT_EQ(passed[0].classId(), 2);
  EXPECT_TRUE(t.tracks().empty());
}

TEST(BitTracker, NearTheViewsEndOnlyWhatWasThereAtTheStartIsANewBit) {
  BitTracker t({});  // view -80..80 mm, no new tracks past 40 once the belt has carried 160 mm
  t.update(0, {seen(1, 60, 0)});
  t.update(0, {seen(1, 60, 0)});  // a standing belt: the bit at 60 mm is one
  ASSERT_EQ(t.tracks().size(), 1u);
  EXPECT_TRUE(t.tracks()[0].confirmed);
  t.update(170, {seen(2, 60, 30)});  // once the belt has moved on: a piece of one leaving
  EXPECT_EQ(t.tracks().size(), 1u);
}

TEST(BitTracker, ABitPastTheWindowButStillInViewMakesNoNewTrack) {
  BitTracker t({});  // view -80..80 mm
  t.update(0, {seen(3, -60, 10)});
  t.update(10, {seen(3, -50, 10)});
  // The window ends at -30: passed at travel 35 (-25), still seen at -15 and -5.
  ASSERT_EQ(t.dropPassed(35, -30).size(), 1u);
  t.update(45, {seen(3, -15, 10)});
  t.update(55, {seen(3, -5, 10)});
  EXPECT_TRUE(t.tracks().empty());
  // A new bit coming in beside it is one.
  t.update(65, {seen(3, 5, 10), seen(5, -60, -20)});
  ASSERT_EQ(t.tracks().size(), 1u);
  EXPECT_EQ(t.tracks()[0].classId(), 5);
}

TEST(BitTracker, TheTravelDirectionIsTheBeltsNotTheImages) {
  TrackerOptions o;
  o.travel_direction = {0, -2};  // down the world's y axis, any length
  BitTracker t(o);
  t.update(0, {seen(0, 5, 40)});
  t.update(10, {seen(0, 5, 30)});
  ASSERT_EQ(t.tracks().size(), 1u);
  EXPECT_EQ(t.tracks()[0].hits, 2);
  EXPECT_NEAR(t.worldAt(t.tracks()[0], 50).y, -10, 1e-9);
}

}  // namespace
}  // namespace picker::conveyor
