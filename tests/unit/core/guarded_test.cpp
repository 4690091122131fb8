// The catch at every device call and thread entry, and the fault injection that tests it.
#include <gtest/gtest.h>

#include <stdexcept>

#include "core/fault_injection.hpp"
#include "core/guarded.hpp"

namespace picker {
namespace {

size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

TEST(ExceptionGuard, AnExceptionIsAnErrorOfItsKindNamingTheComponentAndTheCall) {
  ExceptionGuard guard("camera");
  Status ok = guard.call("capture", [] { return success(); });
  EXPECT_TRUE(ok);
  Expected<int> e = guard.call("capture", []() -> Expected<int> { throw std::runtime_error("driver bug"); });
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().code, ErrorCode::kException);
  EXPECT_EQ(e.error().message, "camera: exception in capture: driver bug");
  Status unknown = guard.call("connect", []() -> Status { throw 42; });
  ASSERT_FALSE(unknown);
  EXPECT_EQ(unknown.error().message, "camera: exception in connect: unknown exception");
}

TEST(ExceptionGuard, TheSameExceptionEveryCallIsLoggedOnce) {
  ExceptionGuard guard("robot");
  const auto status = [&](const char* what) {
    return guard.call("status", [&]() -> int { throw std::runtime_error(what); }, [](const std::string&) { return -1; });
  };
  testing::internal::CaptureStderr();
  for (int i = 0; i < 50; ++i) EXPECT_EQ(status("stuck"), -1);
  EXPECT_EQ(status("other"), -1);
  EXPECT_EQ(status("stuck"), -1);  // a change of text is logged again
  const std::string out = testing::internal::GetCapturedStderr();
  EXPECT_EQ(count(out, "exception in status: stuck"), 2u) << out;
  EXPECT_EQ(count(out, "exception in status: other"), 1u) << out;
}

TEST(ExceptionGuard, RunSwallowsWhatAVoidCallThrows) {
  ExceptionGuard guard("dio");
  bool ran = false;
  guard.run("setOutput", [&] {
    ran = true;
    throw std::logic_error("no such channel");
  });
  EXPECT_TRUE(ran);
}

TEST(RunGuarded, SaysWhetherTheBodyReturnedAndWhatItThrew) {
  std::string what;
  EXPECT_TRUE(runGuarded("plc", "worker", [] {}, &what));
  EXPECT_TRUE(what.empty());
  EXPECT_FALSE(runGuarded("plc", "worker", [] { throw std::runtime_error("poll failed"); }, &what));
  EXPECT_EQ(what, "poll failed");
}

TEST(FaultInjector, EachInjectedFailureHasItsKindAndTheThrowComesOnce) {
  FaultInjection f;
  f.fail_on_connect = true;
  f.disconnect_after_ops = 2;
  f.throw_after_ops = 3;
  f.fail_after_ops = 4;
  FaultInjector in(f);
  EXPECT_EQ(in.onConnect("camera").error().code, ErrorCode::kRefused);
  bool vanish = false;
  EXPECT_TRUE(in.onOperation("camera", &vanish));
  Status s = in.onOperation("camera", &vanish);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, ErrorCode::kDisconnected);
  EXPECT_TRUE(vanish);
  EXPECT_THROW(in.onOperation("camera", &vanish), std::runtime_error);
  s = in.onOperation("camera", &vanish);  // 4: fails, does not throw
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, ErrorCode::kFailed);
  EXPECT_NE(s.error().message.find("fail_after_ops"), std::string::npos);
}

TEST(Error, PrefixedKeepsTheKind) {
  const Error e = prefixed("camera (openni2) dev: ", Error{"no depth frame within 200 ms", ErrorCode::kTimeout});
  EXPECT_EQ(e.message, "camera (openni2) dev: no depth frame within 200 ms");
  EXPECT_EQ(e.code, ErrorCode::kTimeout);
  EXPECT_EQ(Error{"x"}.code, ErrorCode::kFailed);
}

}  // namespace
}  // namespace picker
