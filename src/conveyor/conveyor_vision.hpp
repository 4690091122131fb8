#pragma once
// The conveyor station's vision, one frame at a time: the detector finds and classifies each bit,
// the orientation stage turns its box into an axis, an Eq. 9 angle and a heading, and the
// pixel-to-world calibration puts its centre on the belt in millimetres.
#include <opencv2/core.hpp>

#include <memory>
#include <string>
#include <vector>

#include "conveyor/bit_classifier.hpp"
#include "conveyor/bit_detector.hpp"
#include "conveyor/conveyor_config.hpp"
#include "core/error.hpp"

namespace picker::conveyor {

struct BitResult {
  int class_id = 0;
  std::string class_name;
  float score = 0;      // objectness x class probability
  int detector_class_id = 0;  // the detector's own guess (the same where no classifier is configured)
  cv::Rect2d box_px;
  // The orientation stage's answer; where it found no elongated part in the box (`oriented`
  // false, `why_not` says why) the centre is the box's and the angle its longer side's.
  bool oriented = false;
  std::string why_not;
  cv::RotatedRect rect_px;
  cv::Point2d center_px;
  double angle_deg = 0;    // Eq. 9, [0, 180), counter-clockwise as seen (image y up)
  double heading_deg = 0;  // shank to tip, [0, 360)
  cv::Point2d position_mm; // the centre on the belt (calibration's frame)
  double length_mm = 0, width_mm = 0;  // the outline's sides on the belt (the box's, not oriented)
  // The frame's edges the bit reaches (kLeft | kTop | kRight | kBottom): part of it may lie
  // outside, and with it the true centre and class. Where the belt carries bits across that
  // edge, a tracker waits for the frame that sees it whole; across the belt, the view holds the
  // belt's whole width and a bit at that edge is only near it.
  enum Edge { kLeft = 1, kTop = 2, kRight = 4, kBottom = 8 };
  int edges = 0;
};

struct VisionTiming {
  DetectionTiming detection;
  double detection_ms = 0, orientation_ms = 0, classification_ms = 0, total_ms = 0;
};

class ConveyorVision {
 public:
  static Expected<std::unique_ptr<ConveyorVision>> create(const ConveyorConfig& config);

  // `bgr` must have the configured image size: the calibration holds for it only.
  Expected<std::vector<BitResult>> process(const cv::Mat& bgr, VisionTiming* timing = nullptr);

  const ConveyorConfig& config() const { return config_; }
  cv::Point2d toWorld(const cv::Point2d& px) const;

 private:
  ConveyorVision(ConveyorConfig config, std::unique_ptr<BitDetector> detector, std::unique_ptr<BitClassifier> classifier,
                 cv::Matx33d pixel_to_world);
  // One detection's bit: its outline and axis, where it lies on the belt, its size and the edges
  // of the image it touches.
  BitResult describe(const Detection& d, const cv::Mat& colour) const;
  // The classifier's class and score for each bit the orientation turned; those below their
  // class's min_score go.
  void reclassify(const cv::Mat& colour, const std::vector<Detection>& detections, std::vector<BitResult>& bits) const;
  ConveyorConfig config_;
  std::unique_ptr<BitDetector> detector_;
  std::unique_ptr<BitClassifier> classifier_;  // null: the detector's class stands
  cv::Matx33d pixel_to_world_;
};

// For people: each bit's box, axis and heading arrow, class and score.
void drawBits(cv::Mat& bgr, const std::vector<BitResult>& bits);

}  // namespace picker::conveyor
