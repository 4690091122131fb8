#include "motion/path_profile.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "motion/move_estimate.hpp"

namespace picker::motion {
namespace {

constexpr double kMinSegmentMm = 1e-6;
constexpr double kPi = 3.14159265358979323846;

// The fastest the TCP may pass the corner between two segments: a turn of angle `turn` (rad,
// 0 straight on) blended within `zone` mm of the corner is an arc of radius zone / tan(turn / 2).
double cornerSpeed(const Eigen::Vector3d& in, const Eigen::Vector3d& out, double zone, double accel) {
  if (zone <= 0 || in.norm() < kMinSegmentMm || out.norm() < kMinSegmentMm) return 0;
  const double c = std::clamp(in.normalized().dot(out.normalized()), -1.0, 1.0);
  const double turn = std::acos(c);
  if (turn < 1e-9) return std::numeric_limits<double>::infinity();
  if (turn > kPi - 1e-6) return 0;
  const double radius = zone / std::tan(turn / 2);
  return std::sqrt(accel * radius);
}

}  // namespace

PathProfile::PathProfile(const Pose& at) : rest_(at) {}

PathProfile::PathProfile(const Pose& from, const Path& path, const Limits& limits) : rest_(from) {
  const size_t n = path.points.size();
  if (n == 0) return;
  segments_.resize(n);
  Pose prev = from;
  for (size_t i = 0; i < n; ++i) {
    Segment& s = segments_[i];
    const double f = std::clamp(path.points[i].speed_fraction, 0.01, 1.0);
    s.from = prev;
    s.to = path.points[i].pose;
    s.length = travelMm(s.from, s.to);
    s.v_peak = limits.speed_mm_s * f;
    s.accel = limits.accel_mm_s2 * f;
    prev = s.to;
  }
  // Speeds at the points: 0 at both ends, the corner's limit between, then what acceleration can
  // reach forwards and what braking allows backwards.
  std::vector<double> v(n + 1, 0.0);
  for (size_t i = 0; i + 1 < n; ++i) {
    const Segment& a = segments_[i];
    const Segment& b = segments_[i + 1];
    const Eigen::Vector3d in = a.to.translation() - a.from.translation();
    const Eigen::Vector3d out = b.to.translation() - b.from.translation();
    // A segment that mostly turns the tool has no direction to blend along.
    const bool turns = in.norm() < a.length - 1e-6 || out.norm() < b.length - 1e-6;
    const double zone = std::min({path.blend_mm, in.norm() / 2, out.norm() / 2});
    v[i + 1] = turns ? 0.0 : std::min({a.v_peak, b.v_peak, cornerSpeed(in, out, zone, std::min(a.accel, b.accel))});
  }
  for (size_t i = 0; i < n; ++i)
    v[i + 1] = std::min(v[i + 1], std::sqrt(v[i] * v[i] + 2 * segments_[i].accel * segments_[i].length));
  for (size_t i = n; i-- > 0;)
    v[i] = std::min(v[i], std::sqrt(v[i + 1] * v[i + 1] + 2 * segments_[i].accel * segments_[i].length));
  double t = 0;
  for (size_t i = 0; i < n; ++i) {
    Segment& s = segments_[i];
    s.v_in = v[i];
    s.v_out = v[i + 1];
    s.t_start = t;
    if (s.length < kMinSegmentMm) continue;
    const double a = s.accel;
    s.v_peak = std::min(s.v_peak, std::sqrt((2 * a * s.length + s.v_in * s.v_in + s.v_out * s.v_out) / 2));
    s.v_peak = std::max({s.v_peak, s.v_in, s.v_out});
    s.t_acc = (s.v_peak - s.v_in) / a;
    s.t_dec = (s.v_peak - s.v_out) / a;
    const double d_acc = (s.v_peak * s.v_peak - s.v_in * s.v_in) / (2 * a);
    const double d_dec = (s.v_peak * s.v_peak - s.v_out * s.v_out) / (2 * a);
    s.t_cruise = s.v_peak > 0 ? std::max(0.0, s.length - d_acc - d_dec) / s.v_peak : 0;
    t += s.t_acc + s.t_cruise + s.t_dec;
  }
  duration_s_ = t;
  rest_ = segments_.back().to;
}

double PathProfile::distanceAt(const Segment& s, double t) {
  if (t <= 0) return 0;
  const double a = s.accel;
  if (t <= s.t_acc) return s.v_in * t + 0.5 * a * t * t;
  const double d_acc = s.v_in * s.t_acc + 0.5 * a * s.t_acc * s.t_acc;
  if (t <= s.t_acc + s.t_cruise) return d_acc + s.v_peak * (t - s.t_acc);
  const double td = std::min(t - s.t_acc - s.t_cruise, s.t_dec);
  return std::min(s.length, d_acc + s.v_peak * s.t_cruise + s.v_peak * td - 0.5 * a * td * td);
}

PathProfile::Sample PathProfile::at(double t_s) const {
  if (segments_.empty()) return {rest_, 0};
  if (t_s >= duration_s_) return {rest_, segments_.size()};
  // The segment under way: the last that has started (zero-length ones take no time).
  size_t i = 0;
  while (i + 1 < segments_.size() && segments_[i + 1].t_start <= t_s) ++i;
  const Segment& s = segments_[i];
  const double f = s.length < kMinSegmentMm ? 1.0 : std::clamp(distanceAt(s, t_s - s.t_start) / s.length, 0.0, 1.0);
  Sample out;
  out.passed = i;
  out.pose = Pose::Identity();
  out.pose.translation() = s.from.translation() + f * (s.to.translation() - s.from.translation());
  out.pose.linear() =
      Eigen::Quaterniond(s.from.linear()).slerp(f, Eigen::Quaterniond(s.to.linear())).toRotationMatrix();
  return out;
}

double PathProfile::speedAtPoint(size_t i) const { return i < segments_.size() ? segments_[i].v_out : 0.0; }

}  // namespace picker::motion
