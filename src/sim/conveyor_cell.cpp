#include "sim/conveyor_cell.hpp"

#include <cmath>
#include <sstream>
#include <utility>

namespace picker::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
double rad(double deg) { return deg * kPi / 180.0; }

// Upstream of the camera's view, so every bit enters it whole; or, for a stopped belt, in it.
SimBelt makeBelt(uint64_t seed, const ConveyorCellOptions& o) {
  if (!o.layout.empty()) return SimBelt(o.layout, o.camera);
  const double half_view = (o.camera.width_px / o.camera.px_per_mm) / 2.0;
  // Wholly in view, 3 mm from its ends, as bits scattered on a standing belt under the camera (one
  // the view's edge cuts is left to the operator: its centre is unknown).
  if (o.in_view) return SimBelt(seed, o.bits, -half_view + 3, half_view - 3, o.camera);
  const double end = -half_view - 25.0;
  return SimBelt(seed, o.bits, end - o.bits * o.pitch_mm, end, o.camera, o.pitch_mm);
}

// A TCP in a bit's frame: along its axis and across it; with the bit's type and half its widest
// width.
struct InBit {
  const BitType* type;
  Eigen::Vector2d axis;
  double along, across, half_w, distance;
};

InBit inBit(const BeltBit& b, double travel, const Eigen::Vector2d& tcp) {
  const BitType& t = screwdriverBits()[static_cast<size_t>(b.class_id)];
  const Eigen::Vector2d axis(std::cos(rad(b.heading_deg)), std::sin(rad(b.heading_deg)));
  const Eigen::Vector2d d = tcp - Eigen::Vector2d(b.belt_mm.x + travel, b.belt_mm.y);
  return InBit{&t, axis, d.dot(axis), d.x() * -axis.y() + d.y() * axis.x(), widestMm(t) / 2, d.norm()};
}

// The bit the TCP aims at: the nearest on the belt with the TCP over it or between it and where a
// finger lands; -1: none.
int aimedBit(const std::vector<BeltBit>& bits, const std::vector<bool>& on_belt, double travel,
             const Eigen::Vector2d& tcp, double stroke_mm) {
  int best = -1;
  double best_d = 1e9;
  for (size_t i = 0; i < bits.size(); ++i) {
    if (!on_belt[i]) continue;
    const InBit g = inBit(bits[i], travel, tcp);
    if (std::abs(g.along) <= g.type->length_mm / 2 && std::abs(g.across) <= stroke_mm / 2 + g.half_w &&
        g.distance < best_d) {
      best_d = g.distance;
      best = static_cast<int>(i);
    }
  }
  return best;
}

// Another bit than `aimed` under a finger, and one in what the closing fingers sweep; -1: none.
std::pair<int, int> jawContacts(const std::vector<BeltBit>& bits, const std::vector<bool>& on_belt, int aimed,
                                const motion::JawFootprint& jaws, double travel) {
  int landed_on = -1, swept = -1;
  for (size_t i = 0; i < bits.size(); ++i) {
    if (!on_belt[i] || static_cast<int>(i) == aimed) continue;
    const auto& b = bits[i];
    const BitType& t = screwdriverBits()[static_cast<size_t>(b.class_id)];
    const cv::RotatedRect shape = motion::outline({b.belt_mm.x + travel, b.belt_mm.y}, b.heading_deg, t.length_mm, widestMm(t));
    if (motion::overlaps(shape, jaws.fingers[0]) || motion::overlaps(shape, jaws.fingers[1]))
      landed_on = static_cast<int>(i);
    else if (motion::overlaps(shape, jaws.sweep))
      swept = static_cast<int>(i);
  }
  return {landed_on, swept};
}

}  // namespace

ConveyorCell::ConveyorCell(const ConveyorCellOptions& options, const Clock& clock)
    : o_(options),
      clock_(clock),
      belt_(makeBelt(options.seed, options)) {
  on_belt_.assign(belt_.bits().size(), true);
  changed_at_ = clock_.now();
}

void ConveyorCell::load(uint64_t seed) {
  std::lock_guard<std::mutex> lock(mutex_);
  belt_ = makeBelt(seed, o_);
  on_belt_.assign(belt_.bits().size(), true);
  placed_.clear();
  held_ = -1;
  speed_ = 0;
  travel_at_change_ = 0;
  changed_at_ = clock_.now();
}

double ConveyorCell::travelLocked(TimePoint at) const { return travel_at_change_ + speed_ * toS(at - changed_at_); }

void ConveyorCell::run(double speed_mm_s) {
  std::lock_guard<std::mutex> lock(mutex_);
  const TimePoint now = clock_.now();
  travel_at_change_ = travelLocked(now);
  changed_at_ = now;
  speed_ = speed_mm_s;
}

double ConveyorCell::travel(TimePoint at) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return travelLocked(at);
}

double ConveyorCell::speed() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return speed_;
}

ConveyorImage ConveyorCell::render(TimePoint at, uint64_t frame_seed) const {
  std::vector<bool> on_belt;
  ConveyorCameraOptions camera = o_.camera;
  double travel = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    on_belt = on_belt_;
    camera.belt_speed_mm_s = speed_;
    travel = travelLocked(at);
  }
  return belt_.frame(travel, frame_seed, on_belt, camera);
}

Eigen::Vector3d ConveyorCell::bitInBase(int bit, TimePoint at) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto& b = belt_.bits().at(static_cast<size_t>(bit));
  return o_.base_T_belt * Eigen::Vector3d(b.belt_mm.x + travelLocked(at), b.belt_mm.y, 0);
}

GraspReport ConveyorCell::close(const Pose& base_T_tcp, double, TimePoint at) {
  std::lock_guard<std::mutex> lock(mutex_);
  GraspReport r;
  if (held_ >= 0) {
    r.outcome = GraspOutcome::kHolding;
    r.part = held_;
    return r;
  }
  const Pose belt_T_tcp = o_.base_T_belt.inverse() * base_T_tcp;
  const Eigen::Vector3d p = belt_T_tcp.translation();
  const Eigen::Vector3d z = belt_T_tcp.linear().col(2), x = belt_T_tcp.linear().col(0);
  const double travel = travelLocked(at);
  std::ostringstream why;
  why.precision(1);
  why << std::fixed;
  if (z.z() > -std::cos(rad(15))) {
    r.detail = "the gripper does not point down at the belt";
    return r;
  }
  const auto& bits = belt_.bits();
  // The bit aimed at: the nearest with the TCP over it or between it and where a finger lands.
  const int best = aimedBit(bits, on_belt_, travel, p.head<2>(), o_.jaws.stroke_mm);
  if (best < 0) {
    r.detail = "no bit between the jaws";
    return r;
  }
  const auto [landed_on, swept] = jawContacts(
      bits, on_belt_, best, motion::jawFootprint({p.x(), p.y()}, std::atan2(x.y(), x.x()) * 180 / kPi, o_.jaws), travel);
  const InBit g = inBit(bits[static_cast<size_t>(best)], travel, p.head<2>());
  const BitType& t = *g.type;
  const Eigen::Vector2d& axis = g.axis;
  const double along = g.along, across = g.across, half_w = g.half_w;
  const Eigen::Vector2d closing = Eigen::Vector2d(x.x(), x.y()).normalized();
  const double square_err = std::asin(std::min(1.0, std::abs(closing.dot(axis)))) * 180 / kPi;
  r.part = best;
  if (landed_on >= 0) {
    r.outcome = GraspOutcome::kCollision;
    r.part = landed_on;
    why << "a finger lands on bit " << landed_on << " beside bit " << best;
    r.detail = why.str();
  } else if (swept >= 0) {
    r.outcome = GraspOutcome::kTwoParts;
    why << "two bits between the jaws (" << best << " and " << swept << ")";
    r.detail = why.str();
  } else if (p.z() < 0.5) {
    r.outcome = GraspOutcome::kCollision;
    why << "the fingers reach the belt (" << p.z() << " mm above it)";
    r.detail = why.str();
  } else if (p.z() > 2 * half_w) {
    why << "the fingers close above the bit (" << p.z() << " mm above the belt, the bit " << 2 * half_w << " mm high)";
    r.detail = why.str();
    r.outcome = GraspOutcome::kNoPart;
  } else if (square_err > o_.max_square_error_deg) {
    r.outcome = GraspOutcome::kOffCentre;
    why << "the jaws are " << square_err << " deg from square to the bit";
    r.detail = why.str();
  } else if (std::abs(across) > o_.jaws.stroke_mm / 2 - half_w) {
    r.outcome = GraspOutcome::kOffCentre;
    why << "the bit is " << across << " mm off the jaws' centre: a finger lands on it";
    r.detail = why.str();
  } else if (std::abs(along) > t.length_mm / 2 - o_.grip_margin_mm) {
    r.outcome = GraspOutcome::kOffCentre;
    why << "the jaws close " << along << " mm along the bit from its middle, past its end";
    r.detail = why.str();
  } else {
    r.outcome = GraspOutcome::kHolding;
    held_ = best;
    held_at_ = base_T_tcp;
    held_along_ = along;
    on_belt_[static_cast<size_t>(best)] = false;
  }
  return r;
}

void ConveyorCell::release(const Pose& base_T_tcp) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (held_ < 0) return;
  const auto& b = belt_.bits()[static_cast<size_t>(held_)];
  // The bit turns with the gripper: its heading about the base z moves by the TCP's turn.
  const Eigen::Vector3d x0 = held_at_.linear().col(0), x1 = base_T_tcp.linear().col(0);
  const double turn = std::atan2(x1.y(), x1.x()) - std::atan2(x0.y(), x0.x());
  const Eigen::Vector3d belt_axis = o_.base_T_belt.linear() * Eigen::Vector3d(std::cos(rad(b.heading_deg)),
                                                                              std::sin(rad(b.heading_deg)), 0);
  double heading = (std::atan2(belt_axis.y(), belt_axis.x()) + turn) * 180 / kPi;
  heading = std::fmod(std::fmod(heading, 360.0) + 360.0, 360.0);
  // Its middle: held `along` from it towards the tip.
  const Eigen::Vector3d tip_dir(std::cos(rad(heading)), std::sin(rad(heading)), 0);
  placed_.push_back({held_, b.class_id, base_T_tcp, heading, base_T_tcp.translation() - held_along_ * tip_dir});
  held_ = -1;
}

bool ConveyorCell::holding() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return held_ >= 0;
}

std::vector<bool> ConveyorCell::onBelt() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return on_belt_;
}

std::vector<PlacedBit> ConveyorCell::placed() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return placed_;
}

}  // namespace picker::sim
