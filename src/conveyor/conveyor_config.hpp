#pragma once
// The conveyor station's vision configuration: the `conveyor:` section of its YAML file (the
// detector, the orientation stage and the pixel-to-world calibration). Read strictly, as the bin
// station's file is: every error names the file, key path and line, what was found and what is
// allowed.
#include <string>
#include <vector>

#include "conveyor/bit_classifier.hpp"
#include "conveyor/bit_detector.hpp"
#include "conveyor/bit_orientation.hpp"
#include "core/error.hpp"

namespace picker::config {
struct KeyDoc;
}

namespace picker::conveyor {

struct ConveyorConfig {
  std::string source_file;
  std::string name = "conveyor";
  DetectorOptions detector;
  // Optional: with a model, the detector only finds bits (class-agnostic) and the classifier names
  // each one it could orient; without one, the detector's own class stands.
  ClassifierOptions classifier;
  OrientationOptions orientation;
  // Pixel to belt coordinates (mm): a `picker calib twopoint` or `picker calib homography` file.
  std::string calibration_file;
  cv::Size image_size{640, 480};  // the camera's frame
};

Expected<ConveyorConfig> loadConveyorConfig(const std::string& path, std::vector<config::KeyDoc>* docs = nullptr);

}  // namespace picker::conveyor
