// Every cell of the PackML table (17 states x 9 commands), against the standard's diagram
// written out independently here.
#include <gtest/gtest.h>

#include "supervisor/packml.hpp"

namespace picker::packml {
namespace {

// Rows: states 1..17; columns: Reset, Start, Stop, Hold, Unhold, Suspend, Unsuspend, Abort,
// Clear. 0 = rejected.
constexpr int kExpected[17][9] = {
    /* 1 Clearing     */ {0, 0, 0, 0, 0, 0, 0, 8, 0},
    /* 2 Stopped      */ {15, 0, 0, 0, 0, 0, 0, 8, 0},
    /* 3 Starting     */ {0, 0, 7, 0, 0, 0, 0, 8, 0},
    /* 4 Idle         */ {0, 3, 7, 0, 0, 0, 0, 8, 0},
    /* 5 Suspended    */ {0, 0, 7, 0, 0, 0, 14, 8, 0},
    /* 6 Execute      */ {0, 0, 7, 10, 0, 13, 0, 8, 0},
    /* 7 Stopping     */ {0, 0, 0, 0, 0, 0, 0, 8, 0},
    /* 8 Aborting     */ {0, 0, 0, 0, 0, 0, 0, 0, 0},
    /* 9 Aborted      */ {0, 0, 0, 0, 0, 0, 0, 0, 1},
    /* 10 Holding     */ {0, 0, 7, 0, 0, 0, 0, 8, 0},
    /* 11 Held        */ {0, 0, 7, 0, 12, 0, 0, 8, 0},
    /* 12 Unholding   */ {0, 0, 7, 0, 0, 0, 0, 8, 0},
    /* 13 Suspending  */ {0, 0, 7, 0, 0, 0, 0, 8, 0},
    /* 14 Unsuspending*/ {0, 0, 7, 0, 0, 0, 0, 8, 0},
    /* 15 Resetting   */ {0, 0, 7, 0, 0, 0, 0, 8, 0},
    /* 16 Completing  */ {0, 0, 7, 0, 0, 0, 0, 8, 0},
    /* 17 Complete    */ {15, 0, 7, 0, 0, 0, 0, 8, 0},
};

class EveryCell : public ::testing::TestWithParam<std::pair<int, int>> {};

TEST_P(EveryCell, MatchesTheStandard) {
  const auto [s, c] = GetParam();
  const auto got = next(static_cast<State>(s), static_cast<Command>(c));
  const int want = kExpected[s - 1][c - 1];
  if (want == 0) {
    EXPECT_FALSE(got.has_value()) << name(static_cast<State>(s)) << " + " << name(static_cast<Command>(c))
                                  << " must be rejected, table gives " << name(*got);
  } else {
    ASSERT_TRUE(got.has_value()) << name(static_cast<State>(s)) << " + " << name(static_cast<Command>(c))
                                 << " must be accepted";
    EXPECT_EQ(static_cast<int>(*got), want);
  }
}

std::vector<std::pair<int, int>> allCells() {
  std::vector<std::pair<int, int>> v;
  for (int s = 1; s <= kStateCount; ++s)
    for (int c = 1; c <= kCommandCount; ++c) v.push_back({s, c});
  return v;
}

INSTANTIATE_TEST_SUITE_P(Packml, EveryCell, ::testing::ValuesIn(allCells()), [](const auto& info) {
  return std::string(name(static_cast<State>(info.param.first))) + "_" +
         name(static_cast<Command>(info.param.second));
});

TEST(Packml, CellCountIs153) { EXPECT_EQ(allCells().size(), 153u); }

TEST(Packml, ActingStatesCompleteAsTheStandardSays) {
  EXPECT_EQ(onComplete(State::kResetting), State::kIdle);
  EXPECT_EQ(onComplete(State::kStarting), State::kExecute);
  EXPECT_EQ(onComplete(State::kStopping), State::kStopped);
  EXPECT_EQ(onComplete(State::kAborting), State::kAborted);
  EXPECT_EQ(onComplete(State::kClearing), State::kStopped);
  EXPECT_EQ(onComplete(State::kHolding), State::kHeld);
  EXPECT_EQ(onComplete(State::kUnholding), State::kExecute);
  EXPECT_EQ(onComplete(State::kSuspending), State::kSuspended);
  EXPECT_EQ(onComplete(State::kUnsuspending), State::kExecute);
  EXPECT_EQ(onComplete(State::kCompleting), State::kComplete);
  EXPECT_EQ(onComplete(State::kExecute), State::kCompleting);
  for (State wait : {State::kStopped, State::kIdle, State::kHeld, State::kSuspended, State::kAborted, State::kComplete})
    EXPECT_FALSE(onComplete(wait).has_value()) << name(wait);
}

TEST(Packml, DiagramCarriesEveryTransition) {
  const std::string d = mermaidDiagram();
  size_t arrows = 0;
  for (size_t p = 0; (p = d.find("-->", p)) != std::string::npos; ++p) ++arrows;
  EXPECT_EQ(arrows, kTransitions.size() + kCompletions.size() + 1);  // + the initial state
  EXPECT_NE(d.find("Idle --> Starting: Start"), std::string::npos);
}

}  // namespace
}  // namespace picker::packml
