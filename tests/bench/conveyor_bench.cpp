// The conveyor station's vision against the simulated belt's truth, in the seed's tables (its
// Tables 3 and 4) and beyond: per class AP at IoU 0.5 and mAP over IoU 0.5:0.95 (COCO's 101-point
// interpolation), and at the configured score thresholds precision, recall, F1 and accuracy
// (right class among the bits found); the mean IoU of what was found; the angle's MAE and RMSE at
// 0, 45, 90 and 125 deg, 30 bits each, detected and oriented end to end; the heading; the time per
// 640 x 480 frame, detection and orientation apart. Seeds default to ones training never used
// (scripts/train-conveyor-detector.py's folders are 1001-1012).
// usage: bench_conveyor [IMAGES=100] [SEED=9001] [SPEED_MM_S=0] [CONFIG=firmware_cfg/conveyor.yaml] [BITS=12]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include "conveyor/conveyor_config.hpp"
#include "conveyor/conveyor_vision.hpp"
#include "sim/conveyor.hpp"

namespace {
using namespace picker;

struct Found {
  int image, class_id;
  float score;
  cv::Rect2d box;
};

double iou(const cv::Rect2d& a, const cv::Rect2d& b) {
  const double inter = (a & b).area();
  return inter <= 0 ? 0 : inter / (a.area() + b.area() - inter);
}

cv::Rect2d truthBox(const sim::BitTruth& t) { return cv::Rect2d(t.box_px.x, t.box_px.y, t.box_px.width, t.box_px.height); }

// COCO-style AP of one class at one IoU threshold: detections by score, each matched greedily to
// the best unmatched truth of its class in its image.
double averagePrecision(const std::vector<Found>& found, const std::vector<std::vector<sim::BitTruth>>& truth, int cls,
                        double threshold) {
  std::vector<const Found*> d;
  for (const auto& f : found)
    if (f.class_id == cls) d.push_back(&f);
  std::sort(d.begin(), d.end(), [](const Found* a, const Found* b) { return a->score > b->score; });
  int positives = 0;
  std::vector<std::vector<bool>> used(truth.size());
  for (size_t i = 0; i < truth.size(); ++i) {
    used[i].assign(truth[i].size(), false);
    for (const auto& t : truth[i]) positives += t.class_id == cls;
  }
  if (positives == 0) return -1;
  std::vector<double> precision, recall;
  int tp = 0, fp = 0;
  for (const Found* f : d) {
    int best = -1;
    double best_iou = threshold;
    for (size_t j = 0; j < truth[f->image].size(); ++j) {
      const auto& t = truth[f->image][j];
      if (t.class_id != cls || used[f->image][j]) continue;
      const double v = iou(f->box, truthBox(t));
      if (v >= best_iou) best_iou = v, best = static_cast<int>(j);
    }
    if (best >= 0) {
      used[f->image][best] = true;
      ++tp;
    } else {
      ++fp;
    }
    precision.push_back(static_cast<double>(tp) / (tp + fp));
    recall.push_back(static_cast<double>(tp) / positives);
  }
  for (int i = static_cast<int>(precision.size()) - 2; i >= 0; --i) precision[i] = std::max(precision[i], precision[i + 1]);
  double ap = 0;
  for (int k = 0; k <= 100; ++k) {
    const double r = k / 100.0;
    const auto it = std::lower_bound(recall.begin(), recall.end(), r);
    ap += it == recall.end() ? 0 : precision[it - recall.begin()];
  }
  return ap / 101;
}

double angleError(double a, double b, double period) {
  double d = std::fmod(std::abs(a - b), period);
  return std::min(d, period - d);
}

}  // namespace

int main(int argc, char** argv) {
  const int images = argc > 1 ? std::atoi(argv[1]) : 100;
  const uint64_t seed = argc > 2 ? std::strtoull(argv[2], nullptr, 10) : 9001;
  const double speed = argc > 3 ? std::atof(argv[3]) : 0;
  const std::string config_path = argc > 4 ? argv[4] : PICKER_SOURCE_DIR "/firmware_cfg/conveyor.yaml";
  const int bits_per_image = argc > 5 ? std::atoi(argv[5]) : 12;
  auto config = conveyor::loadConveyorConfig(config_path);
  if (!config) {
    std::fprintf(stderr, "bench_conveyor: %s\n", config.error().message.c_str());
    return 1;
  }
  // Every detection down to 0.01 for the AP; the configured thresholds give the operating point.
  std::vector<double> operating;
  for (auto& c : config->detector.classes) {
    operating.push_back(c.min_score);
    c.min_score = 0.01;
  }
  auto vision = conveyor::ConveyorVision::create(config.value());
  if (!vision) {
    std::fprintf(stderr, "bench_conveyor: %s\n", vision.error().message.c_str());
    return 1;
  }
  const auto& classes = config->detector.classes;
  const int nc = static_cast<int>(classes.size());
  sim::ConveyorCameraOptions o;
  o.belt_speed_mm_s = speed;
  std::vector<std::vector<sim::BitTruth>> truth;
  std::vector<Found> found;
  std::vector<std::vector<conveyor::BitResult>> results;
  std::vector<double> t_net, t_det, t_orient, t_cls, t_total;
  for (int i = 0; i < images; ++i) {
    const auto img = sim::renderConveyorImage(seed * 1000003ull + static_cast<uint64_t>(i), bits_per_image, o);
    conveyor::VisionTiming t;
    auto r = vision.value()->process(img.bgr, &t);
    if (!r) {
      std::fprintf(stderr, "bench_conveyor: %s\n", r.error().message.c_str());
      return 1;
    }
    t_net.push_back(t.detection.network_ms);
    t_det.push_back(t.detection_ms);
    t_orient.push_back(t.orientation_ms);
    t_cls.push_back(t.classification_ms);
    t_total.push_back(t.total_ms);
    for (const auto& b : r.value()) found.push_back({i, b.class_id, b.score, b.box_px});
    truth.push_back(img.bits);
    results.push_back(r.value());
  }
  size_t truth_n = 0;
  for (const auto& t : truth) truth_n += t.size();
  std::printf("conveyor vision: %d images, %zu bits, seed %llu, belt %.0f mm/s, %s\n", images, truth_n,
              static_cast<unsigned long long>(seed), speed, config_path.c_str());

  // Operating point: class-agnostic greedy matching at IoU 0.5 of the detections above their
  // class's threshold; a match of the wrong class is a miss of the truth's class and a false
  // positive of the detected one.
  const bool verbose = std::getenv("BENCH_VERBOSE") != nullptr;
  std::vector<int> tp(nc), fp(nc), fn(nc);
  int matched = 0, right_class = 0, heading_right = 0, oriented = 0;
  double iou_sum = 0, angle_abs = 0;
  for (int i = 0; i < images; ++i) {
    std::vector<const conveyor::BitResult*> kept;
    for (const auto& b : results[i])
      if (b.score >= operating[b.class_id]) kept.push_back(&b);
    std::sort(kept.begin(), kept.end(), [](auto* a, auto* b) { return a->score > b->score; });
    std::vector<bool> used(truth[i].size(), false);
    for (const auto* b : kept) {
      int best = -1;
      double best_iou = 0.5;
      for (size_t j = 0; j < truth[i].size(); ++j) {
        if (used[j]) continue;
        const double v = iou(b->box_px, truthBox(truth[i][j]));
        if (v >= best_iou) best_iou = v, best = static_cast<int>(j);
      }
      if (best < 0) {
        ++fp[b->class_id];
        if (verbose)
          std::printf("  image %d: stray %s %.2f at %.0f %.0f %.0f x %.0f%s\n", i, classes[b->class_id].name.c_str(), b->score,
                      b->box_px.x, b->box_px.y, b->box_px.width, b->box_px.height, b->oriented ? "" : " (not oriented)");
        continue;
      }
      used[best] = true;
      const auto& t = truth[i][best];
      ++matched;
      iou_sum += best_iou;
      if (b->class_id == t.class_id) {
        ++tp[t.class_id];
        ++right_class;
      } else {
        ++fn[t.class_id];
        ++fp[b->class_id];
        if (verbose)
          std::printf("  image %d: %s taken for %s (%.2f; detector said %s)%s\n", i, t.name.c_str(),
                      classes[b->class_id].name.c_str(), b->score, classes[b->detector_class_id].name.c_str(),
                      b->oriented ? "" : ", not oriented");
      }
      if (b->oriented) {
        ++oriented;
        angle_abs += angleError(b->angle_deg, t.angle_deg, 180);
        heading_right += angleError(b->heading_deg, t.heading_deg, 360) < 90;
      }
    }
    for (size_t j = 0; j < truth[i].size(); ++j)
      if (!used[j]) {
        ++fn[truth[i][j].class_id];
        if (verbose)
          std::printf("  image %d: %s at %.0f %.0f not found\n", i, truth[i][j].name.c_str(), truth[i][j].center_px.x,
                      truth[i][j].center_px.y);
      }
  }
  std::printf("\n  class     AP@0.5  AP@.5:.95  precision  recall     F1   (truth)\n");
  double map50 = 0, map5095 = 0;
  int counted = 0;
  for (int k = 0; k < nc; ++k) {
    const double ap50 = averagePrecision(found, truth, k, 0.5);
    if (ap50 < 0) {
      std::printf("  %-8s  (none in these images)\n", classes[k].name.c_str());
      continue;
    }
    double ap_range = 0;
    for (int s = 0; s < 10; ++s) ap_range += averagePrecision(found, truth, k, 0.5 + 0.05 * s);
    ap_range /= 10;
    const double p = tp[k] + fp[k] ? static_cast<double>(tp[k]) / (tp[k] + fp[k]) : 0;
    const double r = tp[k] + fn[k] ? static_cast<double>(tp[k]) / (tp[k] + fn[k]) : 0;
    std::printf("  %-8s  %6.2f %%  %7.2f %%  %7.2f %%  %6.2f %%  %5.3f  (%d)\n", classes[k].name.c_str(), 100 * ap50,
                100 * ap_range, 100 * p, 100 * r, p + r > 0 ? 2 * p * r / (p + r) : 0, tp[k] + fn[k]);
    map50 += ap50;
    map5095 += ap_range;
    ++counted;
  }
  int all_tp = 0, all_fp = 0, all_fn = 0;
  for (int k = 0; k < nc; ++k) all_tp += tp[k], all_fp += fp[k], all_fn += fn[k];
  const double P = all_tp + all_fp ? static_cast<double>(all_tp) / (all_tp + all_fp) : 0;
  const double R = all_tp + all_fn ? static_cast<double>(all_tp) / (all_tp + all_fn) : 0;
  std::printf("  all       %6.2f %%  %7.2f %%  %7.2f %%  %6.2f %%  %5.3f  (%zu)\n", 100 * map50 / std::max(counted, 1),
              100 * map5095 / std::max(counted, 1), 100 * P, 100 * R, P + R > 0 ? 2 * P * R / (P + R) : 0, truth_n);
  std::printf("  found %d of %zu at IoU >= 0.5, mean IoU %.2f %%, accuracy (right class) %.2f %%\n", matched, truth_n,
              100 * iou_sum / std::max(matched, 1), 100.0 * right_class / std::max(matched, 1));
  std::printf("  oriented %d of %d found: angle MAE %.2f deg, heading right %d (%.2f %%)\n", oriented, matched,
              angle_abs / std::max(oriented, 1), heading_right, 100.0 * heading_right / std::max(oriented, 1));

  // The seed's Table 4, end to end: 30 bits at each set angle (5 images of 6 parallel bits, half
  // of them pointing the other way), detected, matched and oriented.
  std::printf("\n  angle    MAE (deg)  RMSE (deg)  max (deg)  heading right  found\n");
  double all_abs = 0, all_sq = 0;
  int all_n = 0, all_heading = 0;
  for (double target : {0.0, 45.0, 90.0, 125.0}) {
    double sum_abs = 0, sum_sq = 0, worst = 0;
    int n = 0, right = 0, samples = 0;
    for (int i = 0; i < 5; ++i) {
      sim::ConveyorCameraOptions fixed = o;
      fixed.fixed_heading_deg = target + (i % 2 ? 180 : 0);
      const auto img = sim::renderConveyorImage(seed * 7919ull + static_cast<uint64_t>(target) * 100 + i, 6, fixed);
      auto r = vision.value()->process(img.bgr);
      if (!r) return 1;
      for (const auto& t : img.bits) {
        ++samples;
        const conveyor::BitResult* best = nullptr;
        double best_iou = 0.5;
        for (const auto& b : r.value()) {
          const double v = iou(b.box_px, truthBox(t));
          if (b.score >= operating[b.class_id] && v >= best_iou) best_iou = v, best = &b;
        }
        if (!best || !best->oriented) continue;
        const double d = angleError(best->angle_deg, t.angle_deg, 180);
        sum_abs += d;
        sum_sq += d * d;
        worst = std::max(worst, d);
        right += angleError(best->heading_deg, t.heading_deg, 360) < 90;
        ++n;
      }
    }
    std::printf("  %5.0f    %9.2f  %10.2f  %9.2f  %6d / %-4d  %d / %d\n", target, sum_abs / std::max(n, 1),
                std::sqrt(sum_sq / std::max(n, 1)), worst, right, n, n, samples);
    all_abs += sum_abs, all_sq += sum_sq, all_n += n, all_heading += right;
  }
  std::printf("  all      %9.2f  %10.2f             %6d / %d\n", all_abs / std::max(all_n, 1),
              std::sqrt(all_sq / std::max(all_n, 1)), all_heading, all_n);

  const auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
  };
  const auto p95 = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[std::min(v.size() - 1, v.size() * 95 / 100)];
  };
  std::printf("\n  time per 640 x 480 frame (ms)  median    p95\n");
  std::printf("    network                    %6.2f  %6.2f\n", median(t_net), p95(t_net));
  std::printf("    detection (all)            %6.2f  %6.2f\n", median(t_det), p95(t_det));
  std::printf("    orientation (all bits)     %6.2f  %6.2f\n", median(t_orient), p95(t_orient));
  std::printf("    classification (all bits)  %6.2f  %6.2f\n", median(t_cls), p95(t_cls));
  std::printf("    the whole frame            %6.2f  %6.2f\n", median(t_total), p95(t_total));
  return 0;
}
