#pragma once
// The conveyor station's second look at each bit: the bit cut out along the axis the orientation
// stage found, shank to the left, at the camera's own resolution, and classified by a small CNN
// (ONNX, run by OpenCV's DNN module). Aligned so, the classes differ only where the parts do:
// length, tip shape and tip size. scripts/train-conveyor-classifier.py trains it with the same cut.
#include <opencv2/core.hpp>

#include <memory>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace picker::conveyor {

struct ClassifierOptions {
  std::string model;         // ONNX: [N, 3, H, W] BGR / 255 in, [N, classes] probabilities out
  cv::Size patch{304, 48};   // W x H pixels: 76 x 12 mm at 4 px/mm, the longest bit whole
};

struct BitPose {
  cv::Point2d center_px;
  double heading_deg = 0;  // counter-clockwise as seen (image y up)
};

class BitClassifier {
 public:
  static Expected<std::unique_ptr<BitClassifier>> load(const ClassifierOptions& options, int classes);
  ~BitClassifier();

  // One row of class probabilities per pose, all bits in one pass.
  std::vector<std::vector<float>> classify(const cv::Mat& bgr, const std::vector<BitPose>& poses);

  // The patch the network sees: `patch` pixels, centred on the pose, x along the heading.
  static cv::Mat cut(const cv::Mat& bgr, const BitPose& pose, cv::Size patch);

 private:
  struct Net;
  BitClassifier(ClassifierOptions options, int classes, std::unique_ptr<Net> net);
  ClassifierOptions options_;
  int classes_ = 0;
  std::unique_ptr<Net> net_;
};

}  // namespace picker::conveyor
