#pragma once
// The conveyor station's line: the 2D camera, the belt and the vision, with a worker thread that
// captures at the configured rate, finds the bits and follows them across frames by the encoder;
// and the pick planner, which says which tracked bit the robot should take next and where it
// will be when the fingers meet. The supervisor drives the robot; this never moves it.
#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "camera/camera2d.hpp"
#include "conveyor/bit_tracker.hpp"
#include "conveyor/conveyor_config.hpp"
#include "conveyor/conveyor_vision.hpp"
#include "core/clock.hpp"
#include "io/belt/belt.hpp"

namespace picker::conveyor {

struct LineDevices {
  std::unique_ptr<Camera2D> camera;
  std::unique_ptr<Belt> belt;
  std::unique_ptr<ConveyorVision> vision;
};

// The vision worker's failure, for the supervisor to stop on.
struct LineFault {
  enum class Kind { kCameraLost, kCameraFault, kVisionFailed };
  Kind kind = Kind::kCameraLost;
  std::string text;
};

struct LineStats {
  uint64_t frames = 0;
  double last_frame_ms = 0;  // wall clock: capture and vision
  int last_seen = 0;         // bits in the last frame
  TimePoint last_frame_at{};
  TimePoint last_bit_at{};   // the last frame that saw a bit
};

// The bit to take next: where it lies (belt frame) when the fingers meet at `close_at`.
struct PickPlan {
  int track_id = 0;
  int class_id = 0;
  double class_share = 0;
  cv::Point2d at_mm;
  double angle_deg = 0, heading_deg = 0;
  TimePoint close_at{};
  TimePoint descend_at{};  // when the robot leaves the point above it
};

// Seconds the robot needs from where it is to above a bit lying at a belt point along `angle_deg`
// (the supervisor knows the robot).
using ReachTime = std::function<double(const cv::Point2d& belt_mm, double angle_deg)>;

class ConveyorLine {
 public:
  ConveyorLine(ConveyorConfig config, LineDevices devices, const Clock& clock);
  ~ConveyorLine();
  ConveyorLine(const ConveyorLine&) = delete;
  ConveyorLine& operator=(const ConveyorLine&) = delete;

  // Camera and belt; from the supervisor's device-check thread, with the worker stopped.
  Status connect();
  bool cameraConnected() const { return devices_.camera->connected(); }
  BeltStatus beltStatus() { return devices_.belt->status(); }
  Status runBelt(bool on);  // at the configured speed, or stopped

  // The vision worker. start() clears what was tracked: the belt may have changed meanwhile.
  void start();
  void stop();
  bool running() const { return worker_.joinable(); }
  std::optional<LineFault> takeFault();
  LineStats stats() const;

  // The next bit for the robot: the one leaving the reach window first among those it can reach in
  // time. `descend_s` and `close_s` are the last move's and the fingers' durations.
  std::optional<PickPlan> plan(const ReachTime& reach, double descend_s, double close_s);
  // The robot took it: it leaves the tracker.
  void picked(int track_id);
  // A grasp on it failed: after pick.attempts_per_bit it is no longer offered.
  void failed(int track_id);
  // Bits that passed the reach window unpicked, since the last call (confirmed ones: missed).
  std::vector<Track> passed();
  int tracked() const;  // confirmed bits now on the belt's way
  // True when nothing is tracked and no bit was seen for conveyor.empty_belt_s.
  bool beltEmpty() const;

  const ConveyorConfig& config() const { return config_; }
  const std::vector<std::string>& classNames() const { return class_names_; }

 private:
  void work();
  ConveyorConfig config_;
  LineDevices devices_;
  const Clock& clock_;
  std::vector<std::string> class_names_;
  TrackerOptions tracker_options_;  // the config's, with the view from the calibration
  mutable std::mutex mutex_;  // tracker_, stats_, fault_
  BitTracker tracker_;
  LineStats stats_;
  std::optional<LineFault> fault_;
  std::map<int, int> failures_;  // per track id
  std::atomic<bool> quit_{false};
  std::thread worker_;
};

}  // namespace picker::conveyor
