#pragma once
// The conveyor station's detector: a YOLO-family network read from an ONNX file and run by
// OpenCV's DNN module on the CPU. The frame is letterboxed into the network's input (scaled to fit,
// centred, padded grey), the output decoded, each class held to its own score threshold, and
// overlapping boxes of one class resolved by non-maximum suppression at that class's IoU.
//
// Output layouts read (the one is told from the tensor's shape and the class count):
//   YOLOv5-style [1, N, 5 + C]: cx, cy, w, h (input pixels), objectness, C class scores;
//   YOLOv8-style [1, 4 + C, N]: cx, cy, w, h, C class scores (no objectness).
// Scores are taken as they are (the network ends in a sigmoid, as both families export).
#include <opencv2/core.hpp>

#include <memory>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace picker::conveyor {

struct DetectorClass {
  std::string name;
  double min_score = 0.5;  // a detection of this class below it is dropped
  double nms_iou = 0.5;    // two of this class overlapping more: the weaker is dropped
};

struct DetectorOptions {
  std::string model;                   // ONNX file
  std::vector<DetectorClass> classes;  // in the network's output order
  cv::Size input_size{640, 480};       // the network's input, width x height
  // Class-agnostic: every box is a part, its score the objectness (YOLOv5) or best class score
  // (YOLOv8), kept above the lowest class min_score and resolved by NMS at `nms_iou` across
  // classes; the class is left to a classifier (Detection::class_id is the network's best guess).
  bool class_agnostic = false;
  double nms_iou = 0.5;
  double cross_class_iou = 0.7;        // boxes of two classes overlapping more are one part: the weaker goes
  bool rgb = false;                    // the network wants RGB (ultralytics exports); picker's own takes BGR
  int threads = 0;                     // OpenCV's worker threads; 0: its default
};

struct Detection {
  int class_id = 0;
  float score = 0;       // objectness x class score (YOLOv5) or class score (YOLOv8); class-agnostic: objectness
  float objectness = 0;  // YOLOv5's objectness; YOLOv8: the best class score
  cv::Rect2d box_px;   // axis-aligned, in the frame's pixels
};

struct DetectionTiming {
  double preprocess_ms = 0, network_ms = 0, decode_ms = 0;
};

class BitDetector {
 public:
  // Reads and checks the network: it must take a 3-channel image and give one of the layouts
  // above for `options.classes.size()` classes. The error names the file and what did not fit.
  static Expected<std::unique_ptr<BitDetector>> load(const DetectorOptions& options);
  ~BitDetector();

  // `bgr`: an 8-bit, 3-channel frame of any size.
  std::vector<Detection> detect(const cv::Mat& bgr, DetectionTiming* timing = nullptr);

  const DetectorOptions& options() const { return options_; }

 private:
  struct Net;  // cv::dnn::Net, kept out of this header
  BitDetector(DetectorOptions options, std::unique_ptr<Net> net);
  DetectorOptions options_;
  std::unique_ptr<Net> net_;
  enum class Layout { kYolov5, kYolov8 } layout_ = Layout::kYolov5;
};

}  // namespace picker::conveyor
