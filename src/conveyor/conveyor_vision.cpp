#include "conveyor/conveyor_vision.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "calibration/calibration_file.hpp"

namespace picker::conveyor {
namespace {
using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }
constexpr double kPi = 3.14159265358979323846;
}  // namespace

ConveyorVision::ConveyorVision(ConveyorConfig config, std::unique_ptr<BitDetector> detector,
                               std::unique_ptr<BitClassifier> classifier, cv::Matx33d pixel_to_world)
    : config_(std::move(config)),
      detector_(std::move(detector)),
      classifier_(std::move(classifier)),
      pixel_to_world_(pixel_to_world) {}

Expected<std::unique_ptr<ConveyorVision>> ConveyorVision::create(const ConveyorConfig& config) {
  auto cal = calibration::readCalibrationFile(config.calibration_file);
  if (!cal) return Error{"conveyor.camera.calibration_file: " + cal.error().message};
  if ((cal->kind != "twopoint" && cal->kind != "homography") || cal->pixel_to_world.rows != 3 ||
      cal->pixel_to_world.cols != 3)
    return Error{"conveyor.camera.calibration_file: " + config.calibration_file + " is a " + cal->kind +
                 " calibration; the conveyor needs pixel_to_world from `picker calib twopoint` or `picker calib homography`"};
  cv::Mat m;
  cal->pixel_to_world.convertTo(m, CV_64F);
  const cv::Matx33d h(m.ptr<double>());
  auto detector = BitDetector::load(config.detector);
  if (!detector) return Error{"conveyor.detector: " + detector.error().message};
  std::unique_ptr<BitClassifier> classifier;
  if (!config.classifier.model.empty()) {
    auto k = BitClassifier::load(config.classifier, static_cast<int>(config.detector.classes.size()));
    if (!k) return Error{"conveyor.classifier: " + k.error().message};
    classifier = std::move(k.value());
  }
  return std::unique_ptr<ConveyorVision>(new ConveyorVision(config, std::move(detector.value()), std::move(classifier), h));
}

cv::Point2d ConveyorVision::toWorld(const cv::Point2d& px) const {
  const cv::Vec3d w = pixel_to_world_ * cv::Vec3d(px.x, px.y, 1);
  return {w[0] / w[2], w[1] / w[2]};
}

BitResult ConveyorVision::describe(const Detection& d, const cv::Mat& colour) const {
  BitResult r;
  r.class_id = r.detector_class_id = d.class_id;
  r.score = d.score;
  r.box_px = d.box_px;
  const cv::Rect box(cv::Point(static_cast<int>(std::floor(d.box_px.x)), static_cast<int>(std::floor(d.box_px.y))),
                     cv::Point(static_cast<int>(std::ceil(d.box_px.br().x)), static_cast<int>(std::ceil(d.box_px.br().y))));
  const auto o = orientBit(colour, box, config_.orientation);
  r.oriented = o.found;
  if (o.found) {
    r.rect_px = o.rect;
    r.center_px = o.center_px;
    r.angle_deg = o.angle_deg;
    r.heading_deg = o.heading_deg;
  } else {
    r.why_not = o.why_not;
    r.center_px = (d.box_px.tl() + d.box_px.br()) * 0.5;
    r.angle_deg = d.box_px.width >= d.box_px.height ? 0 : 90;
    r.heading_deg = r.angle_deg;
  }
  r.position_mm = toWorld(r.center_px);
  {
    // The sides through the calibration: from the middle to the middle of a long and a short side.
    const double a = r.angle_deg * CV_PI / 180;
    const cv::Point2d along(std::cos(a), -std::sin(a)), across(std::sin(a), std::cos(a));  // image y down
    const double len_px = o.found ? std::max(o.rect.size.width, o.rect.size.height) : std::max(d.box_px.width, d.box_px.height);
    const double wid_px = o.found ? std::min(o.rect.size.width, o.rect.size.height) : std::min(d.box_px.width, d.box_px.height);
    const auto dist = [](const cv::Point2d& p, const cv::Point2d& q) { return std::hypot(p.x - q.x, p.y - q.y); };
    r.length_mm = 2 * dist(toWorld(r.center_px + along * (len_px / 2)), r.position_mm);
    r.width_mm = 2 * dist(toWorld(r.center_px + across * (wid_px / 2)), r.position_mm);
  }
  // At an edge: the box reaches it, or the outline found around it does (a box regressed
  // short of a cut-off bit still has the bit's visible end at the edge).
  constexpr double kBoxEdgePx = 2, kOutlineEdgePx = 3;
  const auto mark = [&](cv::Point2d p, double margin) {
    if (p.x < margin) r.edges |= BitResult::kLeft;
    if (p.y < margin) r.edges |= BitResult::kTop;
    if (p.x > colour.cols - 1 - margin) r.edges |= BitResult::kRight;
    if (p.y > colour.rows - 1 - margin) r.edges |= BitResult::kBottom;
  };
  mark(d.box_px.tl(), kBoxEdgePx);
  mark(d.box_px.br(), kBoxEdgePx);
  if (o.found) {
    cv::Point2f corners[4];
    o.rect.points(corners);
    for (const auto& c : corners) mark(c, kOutlineEdgePx);
  }
  return r;
}

void ConveyorVision::reclassify(const cv::Mat& colour, const std::vector<Detection>& detections,
                                std::vector<BitResult>& bits) const {
  // The classifier names what it can see along its axis; a bit the orientation stage could not
  // turn keeps the detector's guess, scored by its objectness.
  std::vector<BitPose> poses;
  std::vector<size_t> which;
  for (size_t i = 0; i < bits.size(); ++i)
    if (bits[i].oriented) {
      poses.push_back({bits[i].center_px, bits[i].heading_deg});
      which.push_back(i);
    }
  const auto probs = classifier_->classify(colour, poses);
  for (size_t j = 0; j < which.size(); ++j) {
    auto& r = bits[which[j]];
    const auto& p = probs[j];
    const int k = static_cast<int>(std::max_element(p.begin(), p.end()) - p.begin());
    r.class_id = k;
    r.score = detections[which[j]].objectness * p[k];
  }
  std::vector<BitResult> kept;
  for (auto& r : bits)
    if (r.score >= config_.detector.classes[r.class_id].min_score) kept.push_back(std::move(r));
  bits.swap(kept);
  std::sort(bits.begin(), bits.end(), [](const BitResult& a, const BitResult& b) { return a.score > b.score; });
}

Expected<std::vector<BitResult>> ConveyorVision::process(const cv::Mat& bgr, VisionTiming* timing) {
  const auto t0 = Clock::now();
  if (bgr.size() != config_.image_size)
    return Error{"frame is " + std::to_string(bgr.cols) + " x " + std::to_string(bgr.rows) + ", the calibration holds for " +
                 std::to_string(config_.image_size.width) + " x " + std::to_string(config_.image_size.height) +
                 " (conveyor.camera.image_size)"};
  if (bgr.depth() != CV_8U || (bgr.channels() != 3 && bgr.channels() != 1))
    return Error{"frame is not an 8-bit colour or grey image"};
  cv::Mat colour = bgr;
  if (bgr.channels() == 1) cv::cvtColor(bgr, colour, cv::COLOR_GRAY2BGR);
  VisionTiming t;
  const auto detections = detector_->detect(colour, &t.detection);
  t.detection_ms = msSince(t0);
  const auto t1 = Clock::now();
  std::vector<BitResult> out;
  out.reserve(detections.size());
  for (const auto& d : detections) out.push_back(describe(d, colour));
  t.orientation_ms = msSince(t1);
  if (classifier_) {
    const auto t2 = Clock::now();
    reclassify(colour, detections, out);
    t.classification_ms = msSince(t2);
  }
  // Two boxes on one bit (one of the whole, one of a part) orient to the same axis and centre:
  // one bit, one answer, the stronger. Two real bits' centres lie a shank's width apart at least.
  constexpr double kSameBitMm = 2.0;
  std::vector<BitResult> distinct;
  for (auto& r : out) {
    const bool same = r.oriented && std::any_of(distinct.begin(), distinct.end(), [&](const BitResult& k) {
      return k.oriented && std::hypot(k.position_mm.x - r.position_mm.x, k.position_mm.y - r.position_mm.y) < kSameBitMm;
    });
    if (!same) distinct.push_back(std::move(r));
  }
  out.swap(distinct);
  for (auto& r : out) r.class_name = config_.detector.classes[r.class_id].name;
  t.total_ms = msSince(t0);
  if (timing) *timing = t;
  return out;
}

void drawBits(cv::Mat& bgr, const std::vector<BitResult>& bits) {
  for (const auto& b : bits) {
    const cv::Scalar colour = b.oriented ? cv::Scalar(60, 220, 60) : cv::Scalar(40, 40, 230);
    cv::rectangle(bgr, cv::Rect(b.box_px), colour, 1);
    if (b.oriented) {
      cv::Point2f c[4];
      b.rect_px.points(c);
      for (int i = 0; i < 4; ++i) cv::line(bgr, c[i], c[(i + 1) % 4], cv::Scalar(230, 180, 40), 1, cv::LINE_AA);
      const double a = b.heading_deg * kPi / 180, len = std::max(b.rect_px.size.width, b.rect_px.size.height) * 0.5;
      const cv::Point2d tip = b.center_px + cv::Point2d(std::cos(a), -std::sin(a)) * len;
      cv::arrowedLine(bgr, b.center_px, tip, cv::Scalar(0, 200, 255), 2, cv::LINE_AA, 0, 0.2);
    }
    char label[64];
    std::snprintf(label, sizeof label, "%s %.2f", b.class_name.c_str(), b.score);
    cv::putText(bgr, label, cv::Point(static_cast<int>(b.box_px.x), std::max(10, static_cast<int>(b.box_px.y) - 3)),
                cv::FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv::LINE_AA);
  }
}

}  // namespace picker::conveyor
