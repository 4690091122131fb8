#include "conveyor/conveyor_line.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/log.hpp"
#include "motion/jaw_footprint.hpp"

namespace picker::conveyor {

namespace {

TrackerOptions trackerOptions(const ConveyorConfig& c, const ConveyorVision& vision) {
  TrackerOptions o = c.tracking;
  // The view along the travel, from the calibration: where a bit on the belt is seen.
  const double mid = (c.image_size.height - 1) / 2.0;
  const double a = vision.toWorld({0, mid}).x, b = vision.toWorld({c.image_size.width - 1.0, mid}).x;
  o.view_from_mm = std::min(a, b);
  o.view_to_mm = std::max(a, b);
  return o;
}

}  // namespace

std::optional<double> graspOffset(const Track& t, const std::vector<Track>& tracks, const motion::Jaws& jaws, double margin) {
  const double a = t.heading_deg * CV_PI / 180;
  const cv::Point2d axis(std::cos(a), std::sin(a));
  std::vector<cv::RotatedRect> near;
  const double reach = t.length_mm / 2 + jaws.stroke_mm / 2 + jaws.finger_thickness_mm + jaws.finger_width_mm;
  for (const Track& o : tracks) {
    if (o.id == t.id) continue;
    const double len = std::max({o.length_mm, o.width_mm, 1.0}), wid = std::max(o.width_mm, 1.0);
    if (std::hypot(o.belt_mm.x - t.belt_mm.x, o.belt_mm.y - t.belt_mm.y) > reach + len / 2 + margin) continue;
    near.push_back(motion::outline(o.belt_mm, o.angle_deg, len, wid, margin));
  }
  const auto clearAt = [&](double s) {
    const motion::JawFootprint f = motion::jawFootprint(t.belt_mm + axis * s, t.angle_deg + 90, jaws);
    return std::none_of(near.begin(), near.end(), [&](const cv::RotatedRect& n) {
      return motion::overlaps(n, f.sweep) || motion::overlaps(n, f.fingers[0]) || motion::overlaps(n, f.fingers[1]);
    });
  };
  constexpr double kStepMm = 0.5, kOnBitMm = 1.0;
  const double most = std::max(0.0, t.length_mm / 2 - jaws.finger_width_mm / 2 - kOnBitMm);
  for (double s = 0; s <= most + 1e-9; s += kStepMm) {
    if (clearAt(s)) return s;
    if (s > 0 && clearAt(-s)) return -s;
  }
  return std::nullopt;
}

ConveyorLine::ConveyorLine(ConveyorConfig config, LineDevices devices, const Clock& clock, motion::Jaws jaws)
    : config_(std::move(config)),
      devices_(std::move(devices)),
      clock_(clock),
      jaws_(jaws),
      tracker_options_(trackerOptions(config_, *devices_.vision)),
      tracker_(tracker_options_) {
  if (devices_.belt) devices_.belt = std::make_unique<GuardedBelt>(std::move(devices_.belt));
  for (const auto& k : config_.detector.classes) class_names_.push_back(k.name);
  const TrackerOptions& o = tracker_options_;
  if (config_.pick.window_to_mm < o.view_to_mm)
    log::warn("conveyor", "pick.window_mm ends at " + std::to_string(static_cast<int>(config_.pick.window_to_mm)) +
                              " mm, inside the camera's view (to " + std::to_string(static_cast<int>(o.view_to_mm)) +
                              " mm): a bit may pass the window before it has been seen often enough to count as missed");
}

ConveyorLine::~ConveyorLine() {
  quit_ = true;
  if (worker_.joinable()) worker_.join();
}

Status ConveyorLine::connect() {
  if (!devices_.camera->connected())
    if (auto s = devices_.camera->connect(); !s) return Error{"camera: " + s.error().message};
  if (auto s = devices_.belt->connect(); !s) return Error{"belt: " + s.error().message};
  return success();
}

Status ConveyorLine::runBelt(bool on) { return devices_.belt->run(on ? config_.belt.speed_mm_s : 0); }

Status ConveyorLine::start() {
  stop();
  if (worker_.joinable()) return Error{"the camera has not returned from its last capture"};
  stuck_warned_ = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    tracker_ = BitTracker(tracker_options_);
    fault_.reset();
    failures_.clear();
    stats_ = LineStats{};
    stats_.last_bit_at = stats_.last_frame_at = clock_.now();  // a camera that never gives a frame times out too
  }
  quit_ = false;
  done_ = false;
  worker_ = std::thread([this] {
    work();
    done_ = true;
  });
  return success();
}

void ConveyorLine::stop() {
  const bool asked_before = quit_.exchange(true);
  if (!worker_.joinable()) return;
  if (asked_before && stuck_warned_ && !done_) return;  // waited for once already
  // A capture that never returns must not hold the supervisor's tick: the worker is left to end
  // when it does, and start() refuses until then.
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::milliseconds(500);
  while (!done_ && std::chrono::steady_clock::now() < give_up) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (done_) {
    worker_.join();
  } else if (!stuck_warned_) {
    stuck_warned_ = true;
    log::warn("conveyor", "the vision worker is still inside a capture; left to finish");
  }
}

std::shared_ptr<const LineView> ConveyorLine::lastView() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return view_;
}

std::optional<LineFault> ConveyorLine::takeFault() {
  std::lock_guard<std::mutex> lock(mutex_);
  auto f = fault_;
  fault_.reset();
  return f;
}

LineStats ConveyorLine::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

void ConveyorLine::work() {
  const auto fail = [this](LineFault::Kind kind, const std::string& text) {
    if (quit_) return;  // stopped meanwhile: a capture that failed late says nothing of the station now
    std::lock_guard<std::mutex> lock(mutex_);
    fault_ = LineFault{kind, text};
  };
  // Exceptions end here, as a fault the supervisor stops on: never the process.
  try {
    const Duration period = fromMs(1000.0 / config_.camera.fps);
    TimePoint next = clock_.now();
    while (!quit_) {
      const TimePoint t_belt = clock_.now();
      const BeltStatus belt = devices_.belt->status();
      const auto wall0 = std::chrono::steady_clock::now();
      auto frame = devices_.camera->capture();
      if (!frame) {
        const bool lost = !devices_.camera->connected();
        fail(lost ? LineFault::Kind::kCameraLost : LineFault::Kind::kCameraFault, frame.error().message);
        return;
      }
      if (frame->bgr.size() != config_.image_size || frame->bgr.type() != CV_8UC3) {
        fail(LineFault::Kind::kCameraFault, "the camera gave a " + std::to_string(frame->bgr.cols) + " x " +
                                                std::to_string(frame->bgr.rows) + " image of " + std::to_string(frame->bgr.channels()) +
                                                " channel(s); conveyor.camera.image_size is " +
                                                std::to_string(config_.image_size.width) + " x " +
                                                std::to_string(config_.image_size.height) + ", 8-bit colour");
        return;
      }
      // The encoder at the exposure: read just before the capture, moved on by the time to the
      // frame's stamp, back by the camera's latency.
      const double travel = belt.travel_mm + belt.speed_mm_s * (toS(frame->stamp - t_belt) - config_.camera.latency_ms / 1000.0);
      auto found = devices_.vision->process(frame->bgr);
      if (!found) {
        fail(LineFault::Kind::kVisionFailed, found.error().message);
        return;
      }
      auto view = std::make_shared<LineView>();
      view->at = frame->stamp;
      view->time = std::chrono::system_clock::now();
      view->bgr = frame->bgr;
      view->bits = found.value();
      std::vector<Observation> obs;
      for (const auto& b : found.value())
        obs.push_back({b.class_id, b.score, b.position_mm, b.oriented, b.angle_deg, b.heading_deg, b.length_mm, b.width_mm,
                       // the belt runs along the image's x: a bit at the left or right edge is cut off
                       (b.edges & (BitResult::kLeft | BitResult::kRight)) != 0});
      {
        std::lock_guard<std::mutex> lock(mutex_);
        tracker_.update(travel, obs);
        ++stats_.frames;
        stats_.last_frame_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall0).count();
        stats_.last_seen = static_cast<int>(obs.size());
        stats_.last_frame_at = frame->stamp;
        if (!obs.empty()) stats_.last_bit_at = frame->stamp;
        view->frame = ++views_;
        view->vision_ms = stats_.last_frame_ms;
        view->tracked = static_cast<int>(std::count_if(tracker_.tracks().begin(), tracker_.tracks().end(),
                                                       [](const Track& t) { return t.confirmed; }));
        view_ = std::move(view);
      }
      next += period;
      const TimePoint now = clock_.now();
      if (next < now) next = now;  // the vision is slower than the rate: as fast as it goes
      // Sleep in short steps so stop() is prompt; on the station clock's scale.
      while (!quit_ && clock_.now() < next)
        std::this_thread::sleep_for(std::chrono::microseconds(static_cast<int64_t>(
            std::clamp(toMs(next - clock_.now()) * 1000.0 / clock_.scale(), 100.0, 5000.0))));
    }
  } catch (const std::exception& e) {
    fail(LineFault::Kind::kVisionFailed, std::string("exception in the conveyor's vision: ") + e.what());
  } catch (...) {
    fail(LineFault::Kind::kVisionFailed, "unknown exception in the conveyor's vision");
  }
}

std::optional<PickPlan> ConveyorLine::plan(const ReachTime& reach, double descend_s, double close_s) {
  const TimePoint now = clock_.now();
  const BeltStatus belt = devices_.belt->status();
  const double travel = belt.travel_mm;
  const double v = belt.speed_mm_s;
  const auto& p = config_.pick;
  std::lock_guard<std::mutex> lock(mutex_);
  std::optional<PickPlan> best;
  double best_x = -1e18;
  const auto& tracks = tracker_.tracks();
  for (const Track& t : tracks) {
    if (!t.confirmed || !t.oriented) continue;
    if (const auto f = failures_.find(t.id); f != failures_.end() && f->second >= p.attempts_per_bit) continue;
    // A bit the fingers cannot reach without coming down on a neighbour is not offered: it waits
    // for its neighbours to go, or passes (counted missed), or on a standing belt is left to the
    // operator.
    const std::optional<double> offset = graspOffset(t, tracks, jaws_, p.neighbour_margin_mm);
    if (!offset) continue;
    // The fingers' point on the belt, carried with it like the bit's middle.
    Track aim = t;
    const double h = t.heading_deg * CV_PI / 180;
    aim.belt_mm += cv::Point2d(std::cos(h), std::sin(h)) * *offset;
    const double x0 = tracker_.alongAt(t, travel);
    // Seconds from now until the fingers meet: the reach, the wait above, the descent and the
    // close, or later where the bit must first come into the window.
    double tau = 0;
    for (int k = 0; k < 4; ++k) {
      const cv::Point2d above = tracker_.worldAt(aim, travel + v * (tau - descend_s - close_s));
      tau = reach(above, t.angle_deg) + p.lead_ms / 1000.0 + descend_s + close_s;
    }
    if (v > 0 && x0 + v * tau < p.window_from_mm) tau = (p.window_from_mm - x0) / v;
    const cv::Point2d at = tracker_.worldAt(aim, travel + v * tau);
    if (at.x < p.window_from_mm || at.x > p.window_to_mm) continue;  // out of reach
    // The one that leaves the window first.
    if (x0 > best_x) {
      best_x = x0;
      PickPlan plan;
      plan.track_id = t.id;
      plan.class_id = t.classId();
      plan.class_share = t.classShare();
      plan.at_mm = at;
      plan.offset_mm = *offset;
      plan.angle_deg = t.angle_deg;
      plan.heading_deg = t.heading_deg;
      plan.close_at = now + fromMs(tau * 1000);
      plan.descend_at = now + fromMs((tau - descend_s - close_s) * 1000);
      best = plan;
    }
  }
  return best;
}

void ConveyorLine::picked(int track_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  tracker_.markPicked(track_id);
  failures_.erase(track_id);
}

void ConveyorLine::failed(int track_id) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++failures_[track_id];
}

std::vector<Track> ConveyorLine::passed() {
  const double travel = devices_.belt->status().travel_mm;
  std::lock_guard<std::mutex> lock(mutex_);
  return tracker_.dropPassed(travel, config_.pick.window_to_mm);
}

int ConveyorLine::tracked() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(std::count_if(tracker_.tracks().begin(), tracker_.tracks().end(),
                                        [](const Track& t) { return t.confirmed; }));
}

bool ConveyorLine::beltEmpty() const {
  std::lock_guard<std::mutex> lock(mutex_);
  // Only while frames come: a camera that has stopped giving them sees no bits, which is its
  // timeout to report, not an empty belt.
  const TimePoint now = clock_.now();
  const bool none = std::none_of(tracker_.tracks().begin(), tracker_.tracks().end(), [](const Track& t) { return t.confirmed; });
  return none && toS(now - stats_.last_bit_at) > config_.empty_belt_s &&
         toMs(now - stats_.last_frame_at) < config_.camera.capture_timeout_ms;
}

}  // namespace picker::conveyor
