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
#include "motion/jaw_footprint.hpp"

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
  TimePoint last_frame_at{};  // the worker's start until its first frame
  TimePoint last_bit_at{};   // the last frame that saw a bit
};

// The bit to take next: where it lies (belt frame) when the fingers meet at `close_at`.
struct PickPlan {
  int track_id = 0;
  int class_id = 0;
  double class_share = 0;
  cv::Point2d at_mm;         // where the fingers close: on the bit's axis, off its middle where a neighbour is near
  double offset_mm = 0;      // that point from the bit's middle along its heading
  double angle_deg = 0, heading_deg = 0;
  TimePoint close_at{};
  TimePoint descend_at{};  // when the robot leaves the point above it
};

// The last frame the worker saw, with what the vision found in it and what was tracked then: for
// people (the web view), not for the plan.
struct LineView {
  uint64_t frame = 0;  // counts from 1, never starting again
  TimePoint at{};                            // the frame's stamp, station clock
  std::chrono::system_clock::time_point time;  // when it was seen, for people
  cv::Mat bgr;
  std::vector<BitResult> bits;
  int tracked = 0;  // confirmed tracks
  double vision_ms = 0;
};

// Seconds the robot needs from where it is to above a bit lying at a belt point along `angle_deg`
// (the supervisor knows the robot).
using ReachTime = std::function<double(const cv::Point2d& belt_mm, double angle_deg)>;

// Where along bit `t` the fingers close, from its middle along its heading: the point nearest the
// middle at which neither finger lands on another of `tracks` and none lies between them (their
// outlines as seen, grown by `margin_mm`), the fingers wholly on the bit. None where no such point
// exists. Belt coordinates: the neighbours move with it.
std::optional<double> graspOffset(const Track& t, const std::vector<Track>& tracks, const motion::Jaws& jaws,
                                  double margin_mm);

class ConveyorLine {
 public:
  // `jaws`: the gripper's fingers, whose footprint the plan keeps off the neighbours.
  ConveyorLine(ConveyorConfig config, LineDevices devices, const Clock& clock, motion::Jaws jaws = {});
  ~ConveyorLine();
  ConveyorLine(const ConveyorLine&) = delete;
  ConveyorLine& operator=(const ConveyorLine&) = delete;

  // Camera and belt; from the supervisor's device-check thread, with the worker stopped.
  Status connect();
  bool cameraConnected() const { return devices_.camera->connected(); }
  BeltStatus beltStatus() { return devices_.belt->status(); }
  Status runBelt(bool on);  // at the configured speed, or stopped

  // The vision worker. start() clears what was tracked: the belt may have changed meanwhile; it
  // fails while a worker stopped before is still inside a capture. stop() waits for the worker
  // at most half a second (wall clock).
  Status start();
  void stop();
  bool running() const { return worker_.joinable() && !done_; }
  std::optional<LineFault> takeFault();
  LineStats stats() const;
  std::shared_ptr<const LineView> lastView() const;  // null before the first frame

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
  // True when nothing is tracked and no bit was seen for conveyor.empty_belt_s, in frames that
  // still come.
  bool beltEmpty() const;

  const ConveyorConfig& config() const { return config_; }
  const std::vector<std::string>& classNames() const { return class_names_; }

 private:
  void work();
  ConveyorConfig config_;
  LineDevices devices_;
  const Clock& clock_;
  motion::Jaws jaws_;
  std::vector<std::string> class_names_;
  TrackerOptions tracker_options_;  // the config's, with the view from the calibration
  mutable std::mutex mutex_;  // tracker_, stats_, fault_, view_
  BitTracker tracker_;
  LineStats stats_;
  std::optional<LineFault> fault_;
  std::shared_ptr<const LineView> view_;
  uint64_t views_ = 0;
  std::map<int, int> failures_;  // per track id
  std::atomic<bool> quit_{false};
  std::atomic<bool> done_{true};  // the worker has returned
  bool stuck_warned_ = false;
  std::thread worker_;
};

}  // namespace picker::conveyor
