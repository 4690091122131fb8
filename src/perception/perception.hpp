#pragma once
// What the supervisor needs from perception: parts and ordered grasps from one depth frame.
#include <map>
#include <string>
#include <vector>

#include "camera/camera.hpp"
#include "core/error.hpp"
#include "core/pose.hpp"

namespace picker {

struct PerceivedPart {
  Pose camera_T_part = Pose::Identity();
  double score = 0;        // 0..1
  double fitness = 0;      // share of cluster points within the ICP inlier distance
  double rmse_mm = 0;
  int points = 0;
  bool converged = false;
  bool symmetric = false;  // spin about the part z axis is irrelevant
  // Of the part's samples facing the camera, the share where the depth image saw past them
  // (perception/verification.hpp); 0 where not checked.
  double free_space_violation = 0;
  // The share of those samples something nearer hides (a part under another); 0 where not checked.
  double covered = 0;
  // The image's outline of the part's face lies farther from this pose than a refit may move it
  // (perception/face_fit.hpp): a pose put together from pieces of neighbours, or a neighbour's face
  // in the same plane beside it. Its grasps come after every other part's.
  bool outline_disagrees = false;
};

struct GraspCandidate {
  int object = -1;                    // index into objects
  std::string name;
  Pose camera_T_grasp = Pose::Identity();
  Pose base_T_grasp = Pose::Identity();
  double score = 0;
};

// A push that may free a part no grasp reaches (cycle.push): the tool, pointing down, comes down
// at base_T_start beside the part and goes straight on to base_T_end, through where it lies.
struct PushCandidate {
  int object = -1;  // index into objects
  Pose base_T_start = Pose::Identity();
  Pose base_T_end = Pose::Identity();
};

// A pose recognition found and verification threw out, kept so that a person can see why a part
// in view was not taken.
struct RejectedPose {
  Pose camera_T_part = Pose::Identity();
  std::string why;
};

// What the depth image shows inside a configured bin, whatever recognition made of it.
enum class BinContents {
  kUnknown,   // no bin configured: only recognition speaks
  kEmpty,     // nothing above the floor
  kOccupied,  // something above the floor
};

struct PerceptionResult {
  std::vector<PerceivedPart> objects;  // ordered by grasp priority
  std::vector<GraspCandidate> grasps;  // ordered, first is best
  std::vector<PushCandidate> pushes;   // where pushing is on: ordered, first is best
  std::vector<RejectedPose> rejected;
  std::map<std::string, double> timing_ms;
  std::string reason;  // why nothing was found, when nothing was
  BinContents contents = BinContents::kUnknown;
  double occupied_area_mm2 = 0;  // of the bin floor, covered by contents
  double heap_height_mm = 0;     // the highest contents above the floor
};

class Perception {
 public:
  virtual ~Perception() = default;
  virtual Expected<PerceptionResult> perceive(const DepthFrame& frame, const Pose& base_T_camera,
                                              int part_index) = 0;
};

}  // namespace picker
