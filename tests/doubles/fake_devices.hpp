#pragma once
// Test doubles of the device interfaces (tests only): scripted, observable, driven by a clock
// the test advances.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <deque>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>
#include <vector>

#include "camera/camera.hpp"
#include "core/clock.hpp"
#include "core/executor.hpp"
#include "io/bin/bin_exchange.hpp"
#include "io/dio/digital_io.hpp"
#include "io/gripper/gripper.hpp"
#include "motion/robot.hpp"
#include "perception/perception.hpp"
#include "perception/scan_archive.hpp"

namespace picker::test {

class FakeCamera : public Camera {
 public:
  Status connect() override {
    if (refuse_connect) return Error{"camera: refused"};
    connected_ = true;
    return success();
  }
  void disconnect() override { connected_ = false; }
  bool connected() const override { return connected_; }
  Expected<DepthFrame> capture() override {
    ++captures;
    while (hang) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    if (throw_on_capture) throw std::runtime_error("scripted camera exception");
    if (drop_on_capture) connected_ = false;
    if (!connected_) return Error{"camera: not connected", ErrorCode::kDisconnected};
    if (fail_with) return *fail_with;
    DepthFrame f;
    f.intrinsics.width = 4;
    f.intrinsics.height = 2;
    f.depth.assign(malformed ? 7 : 8, 1000);
    return f;
  }
  std::atomic<bool> connected_{false};
  std::atomic<int> captures{0};
  bool refuse_connect = false;
  std::atomic<bool> throw_on_capture{false};
  std::atomic<bool> hang{false};             // a capture blocks while set
  std::atomic<bool> drop_on_capture{false};  // the camera vanishes in the next capture
  std::atomic<bool> malformed{false};        // 7 depth values for 4 x 2 pixels
  std::optional<Error> fail_with;            // every capture returns it, the camera connected
};

// A path takes `move_s` of the clock, its points passed evenly on the way; stop() halts at once.
// `targets` holds every point of every path in order, `paths` the paths.
class FakeRobot : public Robot {
 public:
  explicit FakeRobot(const Clock& c) : clock_(c) {}
  Status connect() override {
    if (throw_on_connect) throw std::runtime_error("scripted robot connect exception");
    if (refuse_connect) return Error{"robot: refused"};
    connected_ = true;
    return success();
  }
  void disconnect() override { connected_ = false; }
  Status moveAlong(const motion::Path& path) override {
    std::lock_guard<std::mutex> l(m_);
    if (!connected_) return Error{"robot: not connected", ErrorCode::kDisconnected};
    if (path.points.empty()) return Error{"robot: empty path"};
    for (const auto& p : path.points) targets.push_back(p.pose);
    paths.push_back(path);
    pose_ = path.points.back().pose;
    points_ = passed_when_still_ = path.points.size();
    started_ = clock_.now();
    until_ = never_finish ? TimePoint::max() : started_ + fromMs(move_s * 1000);
    return success();
  }
  void stop() override {
    std::lock_guard<std::mutex> l(m_);
    ++stops;
    passed_when_still_ = passedLocked();
    until_ = clock_.now();
  }
  RobotStatus status() override {
    std::lock_guard<std::mutex> l(m_);
    if (throw_on_status) throw std::logic_error("scripted robot status exception");
    RobotStatus s;
    s.connected = connected_;
    s.moving = clock_.now() < until_;
    s.waypoints_passed = passedLocked();
    s.base_T_tcp = pose_;
    if (nan_pose) s.base_T_tcp.translation().x() = std::nan("");
    s.fault = fault;
    return s;
  }
  Status clearFault() override {
    fault.clear();
    return success();
  }
  const Clock& clock_;
  std::mutex m_;
  bool connected_ = false;
  std::vector<Pose> targets;
  std::vector<motion::Path> paths;
  int stops = 0;
  double move_s = 0.5;
  bool never_finish = false;  // moves from now on never end (until stop())
  std::atomic<bool> throw_on_connect{false};
  std::atomic<bool> throw_on_status{false};
  std::atomic<bool> refuse_connect{false};
  bool nan_pose = false;
  std::string fault;
  Pose pose_ = Pose::Identity();
  TimePoint until_{}, started_{};
  size_t points_ = 0, passed_when_still_ = 0;

 private:
  size_t passedLocked() const {
    if (clock_.now() >= until_) return passed_when_still_;
    if (until_ == TimePoint::max() || points_ == 0) return 0;
    const double f = toS(clock_.now() - started_) / toS(until_ - started_);
    return std::min(points_ - 1, static_cast<size_t>(f * static_cast<double>(points_)));
  }
};

// Closing succeeds or not from a script; takes `close_s` of the clock.
class FakeGripper : public Gripper {
 public:
  explicit FakeGripper(const Clock& c) : clock_(c) {}
  Status connect() override {
    if (refuse_connect) return Error{"gripper: refused"};
    connected_ = true;
    return success();
  }
  void disconnect() override { connected_ = false; }
  Status open() override {
    ++opens;
    target_ = GripperState::kOpen;
    until_ = clock_.now() + fromMs(close_s * 1000);
    return success();
  }
  Status close() override {
    ++closes;
    if (throw_on_close) throw std::runtime_error("scripted gripper exception");
    bool ok = true;
    if (!outcomes.empty()) {
      ok = outcomes.front();
      outcomes.pop_front();
    }
    target_ = ok ? GripperState::kHolding : GripperState::kClosedEmpty;
    until_ = never_finish ? TimePoint::max() : clock_.now() + fromMs(close_s * 1000);
    return success();
  }
  GripperStatus status() override {
    GripperStatus s;
    s.connected = connected_;
    s.state = !connected_ ? GripperState::kUnknown : clock_.now() < until_ ? GripperState::kMoving : target_;
    return s;
  }
  const Clock& clock_;
  bool connected_ = false;
  int opens = 0, closes = 0;
  double close_s = 0.2;
  std::deque<bool> outcomes;  // front: next close
  std::atomic<bool> refuse_connect{false};
  bool never_finish = false;  // closes from now on never end
  std::atomic<bool> throw_on_close{false};
  GripperState target_ = GripperState::kUnknown;
  TimePoint until_{};
};

// Returns scripted results, one per scan; empty results once the script is used up.
class FakePerception : public Perception {
 public:
  Expected<PerceptionResult> perceive(const DepthFrame&, const Pose&, int) override {
    std::lock_guard<std::mutex> l(m_);
    ++scans;
    if (fail) return Error{"perception: scripted failure"};
    if (throw_exception) throw std::runtime_error("scripted perception exception");
    if (script.empty()) return after;
    auto r = script.front();
    script.pop_front();
    return r;
  }
  // A scan with n parts, one grasp each.
  static PerceptionResult parts(int n) {
    PerceptionResult r;
    for (int i = 0; i < n; ++i) {
      r.objects.push_back(PerceivedPart{});
      GraspCandidate g;
      g.object = i;
      g.base_T_grasp = poseFromXyzRpyDeg({400.0 + 50 * i, 0, 60}, {180, 0, 0});
      g.score = 0.9;
      r.grasps.push_back(g);
    }
    return r;
  }
  std::mutex m_;
  std::deque<PerceptionResult> script;
  PerceptionResult after;  // every scan once the script is done
  std::atomic<int> scans{0};
  bool fail = false;
  std::atomic<bool> throw_exception{false};
};

class FakeBinExchange : public BinExchange {
 public:
  void exchanged() override { ++exchanges; }
  int exchanges = 0;
};

class FakeArchive : public ScanArchive {
 public:
  Expected<std::string> save(const std::string& reason, const DepthFrame&, const PerceptionResult*,
                             int part_index) override {
    reasons.push_back(reason);
    part_indices.push_back(part_index);
    return std::string("/tmp/scan-") + std::to_string(reasons.size());
  }
  std::vector<std::string> reasons;
  std::vector<int> part_indices;
};

class FakeDio : public DigitalIo {
 public:
  Status connect() override {
    if (refuse_connect) return Error{"dio: refused"};
    connected_ = true;
    return success();
  }
  void disconnect() override { connected_ = false; }
  bool connected() const override { return connected_; }
  bool input(int ch) const override {
    std::lock_guard<std::mutex> l(m_);
    return ch < 16 && in[static_cast<size_t>(ch)];
  }
  void setOutput(int ch, bool v) override {
    std::lock_guard<std::mutex> l(m_);
    if (ch < 16) out[static_cast<size_t>(ch)] = v;
  }
  bool output(int ch) const override {
    std::lock_guard<std::mutex> l(m_);
    return ch < 16 && out[static_cast<size_t>(ch)];
  }
  void set(int ch, bool v) {
    std::lock_guard<std::mutex> l(m_);
    in[static_cast<size_t>(ch)] = v;
  }
  mutable std::mutex m_;
  std::array<bool, 16> in{}, out{};
  std::atomic<bool> connected_{false};
  std::atomic<bool> refuse_connect{false};
};

// Jobs run when the test says (runAll), on the test's thread: the same ticks, the same order.
// While `held`, they wait in the queue (a scan still running, as the supervisor sees it).
class ManualExecutor final : public Executor {
 public:
  void post(std::function<void()> job) override {
    if (throw_on_post) throw std::runtime_error("scripted executor exception");
    queue_.push_back(std::move(job));
  }
  void runAll() {
    while (!held && !queue_.empty()) {
      auto job = std::move(queue_.front());
      queue_.pop_front();
      job();
    }
  }
  size_t pending() const { return queue_.size(); }
  bool held = false;
  bool throw_on_post = false;  // the supervisor's own machinery fails: an internal error

 private:
  std::deque<std::function<void()>> queue_;
};

}  // namespace picker::test
