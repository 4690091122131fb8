// Log levels: debug lines are written, and worth formatting, only when debug is switched on.
#include <gtest/gtest.h>

#include "core/log.hpp"

namespace picker::log {
namespace {

TEST(Log, EnabledFollowsTheMinimumLevel) {
  setMinimumLevel(Level::kInfo);
  EXPECT_FALSE(enabled(Level::kDebug));
  EXPECT_TRUE(enabled(Level::kInfo));
  EXPECT_TRUE(enabled(Level::kError));
  setMinimumLevel(Level::kError);
  EXPECT_FALSE(enabled(Level::kWarning));
  EXPECT_TRUE(enabled(Level::kError));
  setMinimumLevel(Level::kDebug);
  EXPECT_TRUE(enabled(Level::kDebug));
  // What write prints follows the same test.
  testing::internal::CaptureStderr();
  debug("test", "shown");
  setMinimumLevel(Level::kInfo);
  debug("test", "hidden");
  const std::string out = testing::internal::GetCapturedStderr();
  EXPECT_NE(out.find("shown"), std::string::npos);
  EXPECT_EQ(out.find("hidden"), std::string::npos);
}

}  // namespace
}  // namespace picker::log
