#pragma once
// Hypothesis verification against the depth image: a found pose must not put the part where the
// camera sees through. Each of the model's samples that faces the camera is projected into the
// image; where the image measured a surface farther than the sample by more than the tolerance,
// the camera saw past the part there, and the sample contradicts the pose. Occluded samples (the
// image nearer) and pixels without data say nothing. A part slid along its axis under a neighbour,
// or a pose between two touching parts, puts samples over the floor or a gap and is rejected.
// The same projection tells how much of the part something nearer hides: a covered part.
#include "perception/cloud_stages.hpp"
#include "perception/recognition.hpp"

namespace picker::perception {

struct FreeSpaceOptions {
  double tolerance_mm = 8.0;    // the image farther than a sample by more than this contradicts it
  double max_violation = 0.1;   // a pose is rejected when more than this share of samples is contradicted
};

struct FreeSpaceResult {
  size_t facing = 0;        // samples facing the camera inside the image
  size_t contradicted = 0;  // of those, where the image saw farther
  size_t supported = 0;     // of those, where the nearest range around it is the sample's within the tolerance
  size_t occluded = 0;      // of those, where the image measured something nearer by more than the tolerance
  double violation() const { return facing ? static_cast<double>(contradicted) / static_cast<double>(facing) : 0.0; }
  // The share of the part's camera-facing side something else hides: a part under another.
  double covered() const { return facing ? static_cast<double>(occluded) / static_cast<double>(facing) : 0.0; }
};

// image: the frame's organized cloud (camera frame, mm; NaN where no data), with its intrinsics.
FreeSpaceResult freeSpaceCheck(const PartModel& model, const Pose& camera_T_part, const Cloud& image,
                               const CameraIntrinsics& intrinsics, const FreeSpaceOptions& options);

}  // namespace picker::perception
