#include "conveyor/bit_detector.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include "conveyor/onnx_net.hpp"

namespace picker::conveyor {

struct BitDetector::Net {
  cv::dnn::Net net;
};

namespace {

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

constexpr int kPadGrey = 114;  // the letterbox's fill, as YOLO trainers pad

struct Letterbox {
  double scale = 1;
  double dx = 0, dy = 0;
};

cv::Mat letterbox(const cv::Mat& bgr, cv::Size input, Letterbox* lb) {
  lb->scale = std::min(static_cast<double>(input.width) / bgr.cols, static_cast<double>(input.height) / bgr.rows);
  const cv::Size scaled(std::max(1, static_cast<int>(std::lround(bgr.cols * lb->scale))),
                        std::max(1, static_cast<int>(std::lround(bgr.rows * lb->scale))));
  if (bgr.size() == input) return bgr;
  cv::Mat out(input, CV_8UC3, cv::Scalar::all(kPadGrey));
  lb->dx = (input.width - scaled.width) / 2;
  lb->dy = (input.height - scaled.height) / 2;
  cv::Mat roi = out(cv::Rect(static_cast<int>(lb->dx), static_cast<int>(lb->dy), scaled.width, scaled.height));
  cv::resize(bgr, roi, scaled, 0, 0, lb->scale < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  return out;
}

}  // namespace

BitDetector::BitDetector(DetectorOptions options, std::unique_ptr<Net> net)
    : options_(std::move(options)), net_(std::move(net)) {}
BitDetector::~BitDetector() = default;

Expected<std::unique_ptr<BitDetector>> BitDetector::load(const DetectorOptions& o) {
  const std::string where = "detector model " + o.model;
  if (o.classes.empty()) return Error{where + ": no classes given"};
  if (o.input_size.width < 32 || o.input_size.height < 32 || o.input_size.width % 32 || o.input_size.height % 32)
    return Error{where + ": input size " + std::to_string(o.input_size.width) + " x " + std::to_string(o.input_size.height) +
                 " is not a multiple of 32 of at least 32"};
  auto read = readOnnxNet(o.model, where);
  if (!read) return read.error();
  auto net = std::make_unique<Net>();
  net->net = read.value();
  if (o.threads > 0) cv::setNumThreads(o.threads);
  // One pass on a grey frame tells the layout and checks the class count (and warms the network).
  auto ran = tryForward(net->net, cv::dnn::blobFromImage(cv::Mat(o.input_size, CV_8UC3, cv::Scalar::all(kPadGrey)), 1 / 255.0),
                        where, "a 3-channel " + std::to_string(o.input_size.width) + " x " + std::to_string(o.input_size.height) + " input");
  if (!ran) return ran.error();
  const cv::Mat out = ran.value();
  const int c = static_cast<int>(o.classes.size());
  const std::string shape = shapeOf(out);
  std::unique_ptr<BitDetector> d(new BitDetector(o, std::move(net)));
  if (out.dims == 3 && out.size[0] == 1 && out.size[2] == 5 + c)
    d->layout_ = Layout::kYolov5;
  else if (out.dims == 3 && out.size[0] == 1 && out.size[1] == 4 + c)
    d->layout_ = Layout::kYolov8;
  else
    return Error{where + ": its output is " + shape + ", which is neither [1, N, 5 + " + std::to_string(c) +
                 "] (YOLOv5) nor [1, 4 + " + std::to_string(c) + ", N] (YOLOv8) for the " + std::to_string(c) +
                 " classes configured"};
  return d;
}

std::vector<Detection> BitDetector::detect(const cv::Mat& frame, DetectionTiming* timing) {
  DetectionTiming t;
  auto t0 = Clock::now();
  cv::Mat bgr = frame;
  if (frame.channels() == 1)
    cv::cvtColor(frame, bgr, cv::COLOR_GRAY2BGR);
  else if (frame.channels() == 4)
    cv::cvtColor(frame, bgr, cv::COLOR_BGRA2BGR);
  Letterbox lb;
  const cv::Mat input = letterbox(bgr, options_.input_size, &lb);
  net_->net.setInput(cv::dnn::blobFromImage(input, 1 / 255.0, cv::Size(), cv::Scalar(), options_.rgb, false));
  t.preprocess_ms = msSince(t0);
  t0 = Clock::now();
  cv::Mat out = net_->net.forward();
  t.network_ms = msSince(t0);
  t0 = Clock::now();

  const int c = static_cast<int>(options_.classes.size());
  cv::Mat rows;  // N x (box, [objectness], scores)
  int first_score = 5;
  if (layout_ == Layout::kYolov5) {
    rows = cv::Mat(out.size[1], out.size[2], CV_32F, out.ptr<float>());
  } else {
    cv::transpose(cv::Mat(out.size[1], out.size[2], CV_32F, out.ptr<float>()), rows);
    first_score = 4;
  }
  double lowest = 1;
  for (const auto& k : options_.classes) lowest = std::min(lowest, k.min_score);
  std::vector<std::vector<cv::Rect2d>> boxes(c);
  std::vector<std::vector<float>> scores(c), objectness_of(c);
  std::vector<std::vector<int>> classes(c);
  for (int i = 0; i < rows.rows; ++i) {
    const float* r = rows.ptr<float>(i);
    const float obj = layout_ == Layout::kYolov5 ? r[4] : 1.f;
    if (obj < lowest) continue;
    const float* s = r + first_score;
    const int k = static_cast<int>(std::max_element(s, s + c) - s);
    const float objectness = layout_ == Layout::kYolov5 ? obj : s[k];
    const float score = options_.class_agnostic ? objectness : obj * s[k];
    if (score < (options_.class_agnostic ? lowest : options_.classes[k].min_score)) continue;
    // Back from the letterboxed input to the frame's pixels.
    const double x1 = (r[0] - r[2] / 2 - lb.dx) / lb.scale, y1 = (r[1] - r[3] / 2 - lb.dy) / lb.scale;
    const double x2 = (r[0] + r[2] / 2 - lb.dx) / lb.scale, y2 = (r[1] + r[3] / 2 - lb.dy) / lb.scale;
    const cv::Rect2d box(cv::Point2d(std::clamp(x1, 0.0, double(bgr.cols)), std::clamp(y1, 0.0, double(bgr.rows))),
                         cv::Point2d(std::clamp(x2, 0.0, double(bgr.cols)), std::clamp(y2, 0.0, double(bgr.rows))));
    if (box.width < 1 || box.height < 1) continue;
    const int group = options_.class_agnostic ? 0 : k;
    boxes[group].push_back(box);
    scores[group].push_back(score);
    classes[group].push_back(k);
    objectness_of[group].push_back(objectness);
  }
  std::vector<Detection> found;
  for (int g = 0; g < c; ++g) {
    if (boxes[g].empty()) continue;
    std::vector<int> keep;
    const auto& k = options_.classes[g];
    cv::dnn::NMSBoxes(boxes[g], scores[g], static_cast<float>(options_.class_agnostic ? lowest : k.min_score),
                      static_cast<float>(options_.class_agnostic ? options_.nms_iou : k.nms_iou), keep);
    for (int i : keep) found.push_back({classes[g][i], scores[g][i], objectness_of[g][i], boxes[g][i]});
  }
  std::sort(found.begin(), found.end(), [](const Detection& a, const Detection& b) { return a.score > b.score; });
  // One part, one answer: where boxes of two classes are the same place, the stronger class holds it.
  std::vector<Detection> kept;
  for (const auto& d : found) {
    const bool same_place = std::any_of(kept.begin(), kept.end(), [&](const Detection& k) {
      const double inter = (k.box_px & d.box_px).area();
      return inter / (k.box_px.area() + d.box_px.area() - inter) > options_.cross_class_iou;
    });
    if (!same_place) kept.push_back(d);
  }
  found.swap(kept);
  t.decode_ms = msSince(t0);
  if (timing) *timing = t;
  return found;
}

}  // namespace picker::conveyor
