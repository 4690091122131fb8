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
#include "conveyor/bit_tracker.hpp"
#include "camera/camera2d.hpp"
#include "core/config.hpp"
#include "io/belt/belt_config.hpp"
#include "core/error.hpp"

namespace picker::config {
struct KeyDoc;
}

namespace picker::conveyor {


// Where and how the robot takes bits off the belt. Belt frame: origin under the image's centre on
// the belt's surface, x along the travel, y across (the image's up), z up; the calibration's
// millimetres are this frame's.
struct PickConfig {
  Pose base_T_belt = Pose::Identity();
  double window_from_mm = -40, window_to_mm = 160;  // the robot's reach along the belt (belt x)
  double grasp_height_mm = 3;   // the TCP above the belt when the fingers meet
  double approach_speed = 1.0;  // of the robot's maximum, to above the bit
  double descend_speed = 0.5;   // down onto it
  double lead_ms = 60;          // the robot waits above the bit at least this long (timing margin)
  double min_class_share = 0.6;  // of the class votes: below, the bit is picked and rejected
  int attempts_per_bit = 2;      // failed grasps on one bit before it is left to pass (or to the operator)
  double neighbour_margin_mm = 1.5;  // neighbours' outlines grown by this against the fingers' footprint
};

// Class to place slot (an index into cycle.place_poses); a class with none goes to reject_slot.
struct SortingConfig {
  std::vector<int> slot_of_class;  // per class id
  int reject_slot = 0;
};

struct ConveyorSimConfig {
  double pitch_mm = 120;  // belt per bit, on average
  double px_per_mm = 4;   // the simulated camera's scale (the calibration file must agree)
  double exposure_ms = 4;  // motion blur: the belt's speed over this time
  double noise_sigma = 3;
  double min_gap_mm = 6;  // between two bits' outlines (a singulating feeder's spacing)
};

struct ConveyorConfig {
  std::string source_file;
  Camera2dConfig camera;
  FaultInjection camera_fault;
  BeltConfig belt;
  PickConfig pick;
  SortingConfig sorting;
  TrackerOptions tracking;
  ConveyorSimConfig sim;
  double empty_belt_s = 15;  // no bit in view or on its way for this long: Suspended (BeltEmpty)
  DetectorOptions detector;
  // Optional: with a model, the detector only finds bits (class-agnostic) and the classifier names
  // each one it could orient; without one, the detector's own class stands.
  ClassifierOptions classifier;
  OrientationOptions orientation;
  // Pixel to belt coordinates (mm): a `picker calib twopoint` or `picker calib homography` file.
  std::string calibration_file;
  cv::Size image_size{640, 480};  // the camera's frame
};

// Reads the `conveyor:` section of `path` (the station file of a `station.kind: conveyor` station,
// whose other sections the station loader reads). `place_slots`: the station's place poses, which
// the sorting recipe indexes; 0 when not known (picker detect), and then not checked.
Expected<ConveyorConfig> loadConveyorConfig(const std::string& path, std::vector<config::KeyDoc>* docs = nullptr,
                                            int place_slots = 0);

}  // namespace picker::conveyor
