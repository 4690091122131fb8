#pragma once
// The simulated conveyor's camera: top-down colour images of screwdriver bits lying on a belt,
// each with its truth (class, centre, angle, heading, boxes), to train the conveyor station's
// detector and to score it. The 12 bit types differ as the real ones do: hex shank, overall length
// (the power and L variants), and the shape and size of the tip (slotted blade width and
// thickness, Phillips size, Torx-like CIC size).
#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace picker::sim {

enum class TipShape { kSlotted, kPhillips, kTorx };

struct BitType {
  std::string name;
  TipShape tip = TipShape::kSlotted;
  double length_mm = 25;      // overall
  double tip_length_mm = 7;   // the shaped end
  double tip_width_mm = 5;    // seen from above: blade width, Phillips cone base, Torx star diameter
  double blade_mm = 0;        // slotted: blade thickness at the edge (its end as seen from above)
  double shank_af_mm = 6.35;  // hex across flats (1/4 inch)
};

// The 12 classes, in class-id order.
const std::vector<BitType>& screwdriverBits();
// Its widest width seen from above (the tip or the hex shank's corners).
double widestMm(const BitType& b);

struct ConveyorCameraOptions {
  int width_px = 640;
  int height_px = 480;
  double px_per_mm = 4.0;
  double belt_speed_mm_s = 0;  // the belt moves along the image's +x
  double exposure_ms = 8;      // motion blur: speed x exposure
  double noise_sigma = 3.0;    // sensor noise, grey levels
  double light_deg = 35;       // direction the light comes from, in the image plane; shadows fall away
  double min_gap_mm = 2.0;     // between two bits' oriented boxes
  // For measured tests (the seed's 30 samples at set angles): every bit of this class and heading.
  int fixed_class = -1;               // -1: random
  double fixed_heading_deg = -1;      // < 0: random
};

// One bit as placed. Pixel coordinates have (0, 0) at the top-left pixel's centre. Angles are as
// seen in the image with y up: counter-clockwise from the image's x axis.
struct BitTruth {
  int id = 0;  // index of the bit among those placed (SimBelt::bits() for a belt's frame)
  int class_id = 0;
  std::string name;
  cv::Point2d center_px;  // the middle of its length
  cv::Point2d center_mm;  // from the image's centre ((W - 1) / 2, (H - 1) / 2), x right, y up
  double angle_deg = 0;    // the long axis, in [0, 180): the seed's Eq. 9
  double heading_deg = 0;  // from shank to tip, in [0, 360)
  cv::Rect box_px;         // axis-aligned, around its silhouette
  cv::RotatedRect obb_px;  // length x widest width, along the axis
};

struct ConveyorImage {
  cv::Mat bgr;
  std::vector<BitTruth> bits;
};

// `count` bits of random classes at random poses, none touching closer than min_gap_mm and all
// inside the image; fewer where no free place was found. The same seed gives the same image.
ConveyorImage renderConveyorImage(uint64_t seed, int count, const ConveyorCameraOptions& options);

// A stretch of belt carrying bits past the fixed camera. Belt coordinates are millimetres in the
// camera's frame as it is at encoder travel 0 (from the image's centre, x along the travel = the
// image's +x, y up); when the encoder reads T, a bit at belt (x, y) is seen at (x + T, y). Bits
// lie wholly across the view (y) and apart by min_gap_mm; along the travel, anywhere in the
// stretch, so a frame may cut one off at the view's ends (its truth then holds what shows).
struct BeltBit {
  int class_id = 0;
  cv::Point2d belt_mm;
  double heading_deg = 0;
  double steel = 195;  // its grey
};

class SimBelt {
 public:
  // `pitch_mm` > 0: one bit's middle in each pitch of belt counted back from to_mm (a feeder's
  // dosing), else each bit wholly inside [from_mm, to_mm].
  SimBelt(uint64_t seed, int count, double from_mm, double to_mm, const ConveyorCameraOptions& camera,
          double pitch_mm = 0);
  // Bits laid by hand (a test's, or a commissioning engineer's arrangement).
  SimBelt(std::vector<BeltBit> bits, const ConveyorCameraOptions& camera) : camera_(camera), bits_(std::move(bits)) {}
  const std::vector<BeltBit>& bits() const { return bits_; }
  // The camera's frame at encoder travel `travel_mm`; each truth's id indexes bits(). The belt's
  // texture and the sensor noise come from `frame_seed`.
  ConveyorImage frame(double travel_mm, uint64_t frame_seed) const;
  // The same with only the bits whose on_belt entry is true (an empty list: all), seen by `camera`
  // (the belt's speed then, for the blur).
  ConveyorImage frame(double travel_mm, uint64_t frame_seed, const std::vector<bool>& on_belt,
                      const ConveyorCameraOptions& camera) const;
  const ConveyorCameraOptions& camera() const { return camera_; }

 private:
  ConveyorCameraOptions camera_;
  std::vector<BeltBit> bits_;
};

}  // namespace picker::sim
