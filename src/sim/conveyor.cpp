#include "sim/conveyor.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace picker::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Each bit is drawn in its own frame at this many times the image's resolution, then warped into
// the image: its edges come out anti-aliased, as a lens gives them.
constexpr double kSupersample = 2.0;
constexpr double kPadPx = 4;
// Power bits (longer than an insert bit) have a short hex with a groove for the holder's ball,
// then a round neck.
constexpr double kInsertMaxMm = 30;
constexpr double kPowerHexMm = 11;
constexpr double kGrooveAtMm = 6.5, kGrooveMm = 1.0, kGrooveHalfMm = 2.6;
constexpr double kNeckMm = 4.2;
constexpr double kShadowMm = 2.5;      // how far a bit's shadow falls from it
constexpr double kShadowDepth = 0.45;  // how much of the light a shadow takes
constexpr double kBoxCoverage = 0.25;  // a pixel this much covered by the bit is in its box

const std::vector<BitType> kBits = {
    {"1s", TipShape::kSlotted, 25, 7, 4.0, 0.5},    {"3s", TipShape::kSlotted, 25, 7, 5.5, 0.8},
    {"2s", TipShape::kSlotted, 25, 7, 5.0, 0.6},    {"7s", TipShape::kSlotted, 25, 7, 6.5, 1.0},
    {"PH2s", TipShape::kPhillips, 25, 7, 5.0, 0},   {"PH1s", TipShape::kPhillips, 25, 6, 4.0, 0},
    {"CIC8", TipShape::kTorx, 25, 6, 2.4, 0},       {"CIC10", TipShape::kTorx, 25, 6, 2.8, 0},
    {"PH3", TipShape::kPhillips, 50, 8, 6.0, 0},    {"PH2", TipShape::kPhillips, 50, 7, 5.0, 0},
    {"PH3L", TipShape::kPhillips, 70, 8, 6.0, 0},   {"PH2L", TipShape::kPhillips, 65, 7, 5.0, 0},
};

enum class Section { kHex, kGroove, kRound, kBlade, kNone };

struct Profile {
  double half_mm = 0;
  Section section = Section::kNone;
};

// The bit's half width seen from above at `x_mm` from the shank's end, and what is there. A hex
// lying on a flat shows its width across corners.
Profile profileAt(const BitType& b, double x_mm) {
  const double hex_half = b.shank_af_mm / std::sqrt(3.0);
  if (x_mm < 0 || x_mm > b.length_mm) return {};
  const double tip_start = b.length_mm - b.tip_length_mm;
  const bool power = b.length_mm > kInsertMaxMm;
  if (x_mm < tip_start) {
    if (!power) return {hex_half, Section::kHex};
    if (x_mm >= kGrooveAtMm && x_mm < kGrooveAtMm + kGrooveMm) return {kGrooveHalfMm, Section::kGroove};
    if (x_mm < kPowerHexMm) return {hex_half, Section::kHex};
    return {kNeckMm / 2, Section::kRound};
  }
  const double t = (x_mm - tip_start) / b.tip_length_mm;  // 0 at the tip's start, 1 at its end
  const double from = power ? kNeckMm / 2 : hex_half * 0.8;
  switch (b.tip) {
    case TipShape::kSlotted: {
      // The blade flares from the shank to its width and runs straight to the edge.
      const double flare = std::min(1.0, t / 0.6);
      return {from + (b.tip_width_mm / 2 - from) * flare, Section::kBlade};
    }
    case TipShape::kPhillips: {
      const double base = b.tip_width_mm / 2;
      if (t < 0.15) return {from + (base - from) * t / 0.15, Section::kRound};
      return {base - (base - 0.35) * (t - 0.15) / 0.85, Section::kRound};
    }
    case TipShape::kTorx: {
      const double star = b.tip_width_mm / 2;
      if (t < 0.3) return {from + (star - from) * t / 0.3, Section::kRound};
      if (t > 0.92) return {star * 0.8, Section::kRound};  // the chamfer at the end
      return {star, Section::kRound};
    }
  }
  return {};
}

double widestOf(const BitType& b) {
  double w = 0;
  for (double x = 0; x <= b.length_mm; x += 0.1) w = std::max(w, 2 * profileAt(b, x).half_mm);
  return w;
}

// Brightness of steel at (x, y) mm in the bit's frame, y across; the light comes from -y, or from
// +y where `light_from_plus_y` (the light is the belt's, not the bit's: which side is lit must not
// tell a model which way the bit points).
double shade(const BitType& b, const Profile& p, double x_mm, double y_mm, bool light_from_plus_y) {
  const double n = std::clamp((light_from_plus_y ? -y_mm : y_mm) / std::max(p.half_mm, 1e-6), -1.0, 1.0);
  double i = 0;
  switch (p.section) {
    case Section::kHex: {
      const double top = b.shank_af_mm / (2 * std::sqrt(3.0)) / p.half_mm;  // the top flat's share
      if (std::abs(n) <= top) i = 0.72 + 0.22 * std::exp(-std::pow((n + 0.25 * top) / (0.3 * top), 2));
      else i = n < 0 ? 0.6 : 0.45;  // the faces to and away from the light
      break;
    }
    case Section::kGroove: i = 0.45; break;
    case Section::kRound:
      i = 0.32 + 0.42 * std::sqrt(1 - n * n) + 0.4 * std::exp(-std::pow((n + 0.35) / 0.12, 2));
      break;
    case Section::kBlade: {
      // Flat, with a bright bevel at the edge as deep as the blade is thick.
      const double to_edge = b.length_mm - x_mm;
      i = to_edge < 1.5 * b.blade_mm ? 0.9 : 0.6 + 0.08 * (1 - std::abs(n));
      break;
    }
    case Section::kNone: return 0;
  }
  // Phillips flutes and Torx lobes: dark grooves along the tip.
  const double tip_start = b.length_mm - b.tip_length_mm;
  if (x_mm > tip_start + 0.3 * b.tip_length_mm) {
    if (b.tip == TipShape::kPhillips && std::abs(std::abs(y_mm) - p.half_mm * 0.35) < 0.22) i *= 0.35;
    if (b.tip == TipShape::kTorx && (std::abs(y_mm) < 0.15 || std::abs(std::abs(y_mm) - p.half_mm * 0.6) < 0.15)) i *= 0.45;
  }
  return i;
}

struct Drawn {
  cv::Mat bgr, mask;  // CV_32FC3 0..255, CV_32F 0..1
  cv::Point2d center;  // of the length, in canvas pixels
};

Drawn drawBit(const BitType& b, double ppm, const cv::Vec3d& tint, bool light_from_plus_y) {
  const double w = widestOf(b);
  const int cols = static_cast<int>(std::ceil(b.length_mm * ppm + 2 * kPadPx));
  const int rows = static_cast<int>(std::ceil(w * ppm + 2 * kPadPx));
  // Pixel (c, r) covers the bit's frame around ((c + 0.5 - pad) / ppm, (r + 0.5 - rows / 2) / ppm).
  Drawn d{cv::Mat(rows, cols, CV_32FC3, cv::Scalar::all(0)), cv::Mat(rows, cols, CV_32F, cv::Scalar(0)),
          {kPadPx - 0.5 + b.length_mm * ppm / 2, rows / 2.0 - 0.5}};
  for (int r = 0; r < rows; ++r) {
    const double y = (r + 0.5 - rows / 2.0) / ppm;
    for (int c = 0; c < cols; ++c) {
      const double x = (c + 0.5 - kPadPx) / ppm;
      const Profile p = profileAt(b, x);
      if (p.section == Section::kNone || std::abs(y) > p.half_mm) continue;
      const double i = shade(b, p, x, y, light_from_plus_y);
      d.bgr.at<cv::Vec3f>(r, c) = cv::Vec3f(static_cast<float>(i * tint[0]), static_cast<float>(i * tint[1]),
                                            static_cast<float>(i * tint[2]));
      d.mask.at<float>(r, c) = 1.f;
    }
  }
  return d;
}

cv::Mat belt(cv::RNG& rng, const ConveyorCameraOptions& o) {
  const cv::Size size(o.width_px, o.height_px);
  // Rubber: a dark grey with slow blotches, a fine grain and a faint weave across the belt.
  cv::Mat coarse(12, 16, CV_32F);
  rng.fill(coarse, cv::RNG::NORMAL, 0, 7);
  cv::Mat blotches;
  cv::resize(coarse, blotches, size, 0, 0, cv::INTER_CUBIC);
  cv::Mat grain(size, CV_32F);
  rng.fill(grain, cv::RNG::NORMAL, 0, 5);
  cv::GaussianBlur(grain, grain, cv::Size(3, 3), 0.8);
  cv::Mat g(size, CV_32F);
  const double weave_px = 1.6 * o.px_per_mm;
  const cv::Point2d light_at(rng.uniform(0.3, 0.7) * o.width_px, rng.uniform(0.3, 0.7) * o.height_px);
  const double reach = std::hypot(o.width_px, o.height_px);
  for (int v = 0; v < o.height_px; ++v)
    for (int u = 0; u < o.width_px; ++u) {
      const double r = std::hypot(u - light_at.x, v - light_at.y) / reach;
      const double lit = 1.0 - 0.35 * r * r;  // the lamp's fall-off
      g.at<float>(v, u) = static_cast<float>(
          (58 + blotches.at<float>(v, u) + grain.at<float>(v, u) + 2.5 * std::sin(2 * kPi * u / weave_px)) * lit);
    }
  cv::Mat out;
  cv::Mat channels[] = {g * 1.06, g * 1.0, g * 0.96};  // a slightly blue grey
  cv::merge(channels, 3, out);
  return out;
}

// A bit's box, grown by the gap, where no other's lies: it is taken (true), else left (false).
// Each claimed box is grown by half the gap on every side, so two grown boxes that do not meet
// leave at least the whole gap between the bits.
bool claim(const cv::RotatedRect& obb, float gap_px, std::vector<cv::RotatedRect>* taken) {
  const cv::RotatedRect grown(obb.center, cv::Size2f(obb.size.width + gap_px, obb.size.height + gap_px), obb.angle);
  std::vector<cv::Point2f> cross;
  if (std::any_of(taken->begin(), taken->end(), [&](const cv::RotatedRect& t) {
        return cv::rotatedRectangleIntersection(grown, t, cross) != cv::INTERSECT_NONE;
      }))
    return false;
  taken->push_back(grown);
  return true;
}

struct BitPlacement {
  int class_id = 0;
  cv::Point2d center_px;
  double heading_deg = 0;
  double steel = 195;
};

// A bit drawn, where it goes in the image, and its truth.
struct DrawnBit {
  Drawn drawn;
  cv::Mat affine;
  BitTruth truth;
};

// Every bit's shadow, cast away from the light, darkening the belt under it.
void castShadows(cv::Mat& image, const std::vector<DrawnBit>& placed, const ConveyorCameraOptions& o) {
  const double ppm = o.px_per_mm, l = o.light_deg * kPi / 180;
  const cv::Point2d away(-std::cos(l) * kShadowMm * ppm, std::sin(l) * kShadowMm * ppm);
  cv::Mat shadow(image.size(), CV_32F, cv::Scalar(0));
  for (const auto& p : placed) {
    cv::Mat m = p.affine.clone();
    m.at<double>(0, 2) += away.x;
    m.at<double>(1, 2) += away.y;
    cv::Mat s;
    cv::warpAffine(p.drawn.mask, s, m, image.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    shadow = cv::max(shadow, s);
  }
  cv::GaussianBlur(shadow, shadow, cv::Size(0, 0), 0.8 * ppm);
  cv::Mat keep = 1.0 - kShadowDepth * shadow, keep3;
  cv::Mat ch[] = {keep, keep, keep};
  cv::merge(ch, 3, keep3);
  image = image.mul(keep3);
}

// The bits as placed, drawn over the belt: shadows, then the bits, the smear of the travel, noise.
// A bit partly outside the image is drawn as far as it shows; one wholly outside has no truth.
void drawPlacements(cv::Mat& image, const std::vector<BitPlacement>& placements, cv::RNG& rng, const ConveyorCameraOptions& o,
                    ConveyorImage* out) {
  const double ppm = o.px_per_mm;
  std::vector<DrawnBit> placed;
  for (size_t k = 0; k < placements.size(); ++k) {
    const auto& p = placements[k];
    const BitType& b = kBits[static_cast<size_t>(p.class_id)];
    const double length_px = b.length_mm * ppm, width_px = widestOf(b) * ppm;
    const double heading = p.heading_deg;
    const cv::Point2d c = p.center_px;
    const cv::Vec3d tint(p.steel * 1.02, p.steel, p.steel * 0.97);
    const double h = heading * kPi / 180, s = 1 / kSupersample;
    // The bit's +y lies along (sin h, cos h) in the image (y down); the light comes from
    // (cos l, -sin l).
    const double l = o.light_deg * kPi / 180;
    Drawn d = drawBit(b, ppm * kSupersample, tint, std::sin(h - l) > 0);
    const double a = std::cos(h) * s, bb = std::sin(h) * s;
    cv::Mat m = (cv::Mat_<double>(2, 3) << a, bb, c.x - a * d.center.x - bb * d.center.y, -bb, a,
                 c.y + bb * d.center.x - a * d.center.y);
    BitTruth t;
    t.id = static_cast<int>(k);
    t.class_id = p.class_id;
    t.name = b.name;
    t.center_px = c;
    t.center_mm = {(c.x - (o.width_px - 1) / 2.0) / ppm, -(c.y - (o.height_px - 1) / 2.0) / ppm};
    t.heading_deg = heading;
    t.angle_deg = std::fmod(heading, 180.0);
    // OpenCV's RotatedRect turns clockwise in the image (y down); the heading counter-clockwise as seen.
    t.obb_px = cv::RotatedRect(cv::Point2f(static_cast<float>(c.x), static_cast<float>(c.y)),
                               cv::Size2f(static_cast<float>(length_px), static_cast<float>(width_px)),
                               static_cast<float>(-heading));
    placed.push_back({std::move(d), m, t});
  }
  castShadows(image, placed, o);  // all of them, then the bits over them
  // The belt moves while the shutter is open.
  const int blur_px = static_cast<int>(std::lround(o.belt_speed_mm_s * o.exposure_ms / 1000.0 * ppm));
  const cv::Mat blur = blur_px > 1 ? cv::Mat(cv::Mat::ones(1, blur_px, CV_32F) / static_cast<float>(blur_px)) : cv::Mat();
  for (auto& p : placed) {
    cv::Mat bgr, alpha;
    cv::warpAffine(p.drawn.bgr, bgr, p.affine, image.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    cv::warpAffine(p.drawn.mask, alpha, p.affine, image.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
    cv::Mat a3;
    cv::Mat ch[] = {alpha, alpha, alpha};
    cv::merge(ch, 3, a3);
    image = image.mul(cv::Scalar::all(1.0) - a3) + bgr.mul(a3);
    // The box holds what the camera sees of the bit, its smear along the travel too.
    if (!blur.empty()) cv::filter2D(alpha, alpha, -1, blur);
    cv::Mat on;
    cv::compare(alpha, kBoxCoverage, on, cv::CMP_GT);
    p.truth.box_px = cv::boundingRect(on);
    if (p.truth.box_px.area() > 0) out->bits.push_back(p.truth);
  }
  if (!blur.empty()) cv::filter2D(image, image, -1, blur);
  cv::Mat noise(image.size(), CV_32FC3);
  rng.fill(noise, cv::RNG::NORMAL, 0, o.noise_sigma);
  image += noise;
  image.convertTo(out->bgr, CV_8UC3);  // saturates
}

}  // namespace

double widestMm(const BitType& b) { return widestOf(b); }

const std::vector<BitType>& screwdriverBits() { return kBits; }

ConveyorImage renderConveyorImage(uint64_t seed, int count, const ConveyorCameraOptions& o) {
  cv::RNG rng(seed * 0x9E3779B97F4A7C15ull + 1);
  const double ppm = o.px_per_mm;
  cv::Mat image = belt(rng, o);
  std::vector<cv::RotatedRect> taken;
  std::vector<BitPlacement> placements;
  constexpr int kTries = 300;
  for (int k = 0; k < count; ++k) {
    const int drawn_cls = rng.uniform(0, static_cast<int>(kBits.size()));
    const int cls = o.fixed_class >= 0 && o.fixed_class < static_cast<int>(kBits.size()) ? o.fixed_class : drawn_cls;
    const BitType& b = kBits[static_cast<size_t>(cls)];
    const double length_px = b.length_mm * ppm, width_px = widestOf(b) * ppm;
    for (int attempt = 0; attempt < kTries; ++attempt) {
      const double drawn_heading = rng.uniform(0.0, 360.0);
      double heading = o.fixed_heading_deg >= 0 ? std::fmod(o.fixed_heading_deg, 360.0) : drawn_heading;
      if (heading >= 360) heading = 0;  // cv::RNG's uniform may return its upper end
      const cv::Point2d c(rng.uniform(0.0, static_cast<double>(o.width_px)), rng.uniform(0.0, static_cast<double>(o.height_px)));
      const cv::RotatedRect obb(cv::Point2f(static_cast<float>(c.x), static_cast<float>(c.y)),
                                cv::Size2f(static_cast<float>(length_px), static_cast<float>(width_px)),
                                static_cast<float>(-heading));
      cv::Point2f corners[4];
      obb.points(corners);
      if (std::any_of(std::begin(corners), std::end(corners), [&](const cv::Point2f& p) {
            return p.x < 1 || p.y < 1 || p.x > o.width_px - 2 || p.y > o.height_px - 2;
          }))
        continue;
      if (!claim(obb, static_cast<float>(o.min_gap_mm * ppm), &taken)) continue;
      placements.push_back({cls, c, heading, rng.uniform(175.0, 215.0)});
      break;
    }
  }
  ConveyorImage out;
  drawPlacements(image, placements, rng, o, &out);
  return out;
}

SimBelt::SimBelt(uint64_t seed, int count, double from_mm, double to_mm, const ConveyorCameraOptions& camera,
                 double pitch_mm)
    : camera_(camera) {
  cv::RNG rng(seed * 0x9E3779B97F4A7C15ull + 7);
  const double ppm = camera.px_per_mm;
  const double half_h = (camera.height_px - 1) / 2.0;
  constexpr int kTries = 300;
  const auto lay = [&] {
    std::vector<BeltBit> bits;
    std::vector<cv::RotatedRect> taken;  // in belt pixels: x = belt_mm.x * ppm, y as the image's
    for (int k = 0; k < count; ++k) {
      const int cls = camera.fixed_class >= 0 && camera.fixed_class < static_cast<int>(kBits.size())
                          ? camera.fixed_class
                          : rng.uniform(0, static_cast<int>(kBits.size()));
      const BitType& b = kBits[static_cast<size_t>(cls)];
      for (int attempt = 0; attempt < kTries; ++attempt) {
        double heading = camera.fixed_heading_deg >= 0 ? std::fmod(camera.fixed_heading_deg, 360.0) : rng.uniform(0.0, 360.0);
        if (heading >= 360) heading = 0;
        const double lo = pitch_mm > 0 ? to_mm - (k + 1) * pitch_mm : from_mm, hi = pitch_mm > 0 ? to_mm - k * pitch_mm : to_mm;
        const cv::Point2d mm(rng.uniform(lo, hi), rng.uniform(-half_h / ppm, half_h / ppm));
        const cv::RotatedRect obb(cv::Point2f(static_cast<float>(mm.x * ppm), static_cast<float>(half_h - mm.y * ppm)),
                                  cv::Size2f(static_cast<float>(b.length_mm * ppm), static_cast<float>(widestOf(b) * ppm)),
                                  static_cast<float>(-heading));
        cv::Point2f corners[4];
        obb.points(corners);
        // Across the view always; along it too when the bits lie anywhere in [from_mm, to_mm].
        if (std::any_of(std::begin(corners), std::end(corners), [&](const cv::Point2f& p) {
              return p.y < 1 || p.y > camera.height_px - 2 ||
                     (pitch_mm <= 0 && (p.x < from_mm * ppm || p.x > to_mm * ppm));
            }))
          continue;
        if (!claim(obb, static_cast<float>(camera.min_gap_mm * ppm), &taken)) continue;
        bits.push_back({cls, mm, heading, rng.uniform(175.0, 215.0)});
        break;
      }
    }
    return bits;
  };
  bits_ = lay();
  // Bits scattered in a stretch are laid again, whole, where one found no room: as a person
  // scattering them spreads them out. A feeder's dosing is laid once.
  for (int again = 1; pitch_mm <= 0 && again < 50 && static_cast<int>(bits_.size()) < count; ++again)
    if (auto more = lay(); more.size() > bits_.size()) bits_ = std::move(more);
}

ConveyorImage SimBelt::frame(double travel_mm, uint64_t frame_seed) const { return frame(travel_mm, frame_seed, {}, camera_); }

ConveyorImage SimBelt::frame(double travel_mm, uint64_t frame_seed, const std::vector<bool>& on_belt,
                             const ConveyorCameraOptions& camera) const {
  cv::RNG rng(frame_seed * 0x9E3779B97F4A7C15ull + 3);
  const auto& o = camera;
  cv::Mat image = belt(rng, o);
  const double ppm = o.px_per_mm;
  std::vector<BitPlacement> placements;
  std::vector<int> index;
  for (size_t i = 0; i < bits_.size(); ++i) {
    if (i < on_belt.size() && !on_belt[i]) continue;
    const auto& b = bits_[i];
    const cv::Point2d px((b.belt_mm.x + travel_mm) * ppm + (o.width_px - 1) / 2.0, (o.height_px - 1) / 2.0 - b.belt_mm.y * ppm);
    const double reach = kBits[static_cast<size_t>(b.class_id)].length_mm * ppm / 2 + 4;
    if (px.x < -reach || px.x > o.width_px - 1 + reach) continue;
    placements.push_back({b.class_id, px, b.heading_deg, b.steel});
    index.push_back(static_cast<int>(i));
  }
  ConveyorImage out;
  drawPlacements(image, placements, rng, o, &out);
  for (auto& t : out.bits) t.id = index[static_cast<size_t>(t.id)];
  return out;
}

}  // namespace picker::sim
