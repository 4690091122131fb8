#pragma once
// What the perception pipeline's stages are given: the pipeline's options, and one frame as the
// stages after segmentation see it.
#include <memory>
#include <optional>

#include "core/config.hpp"
#include "perception/cloud_stages.hpp"

namespace picker::perception {

struct PipelineOptions {
  PerceptionConfig perception;
  GripperConfig gripper;
  double approach_mm = 100.0;
  // The tool's orientation (base frame) the robot comes from and goes back to: the first place
  // pose. Of grasps equally good, the one the wrist turns least to reach is taken.
  std::optional<Eigen::Matrix3d> base_R_tool;
  std::optional<BinConfig> bin;  // absent: the bin is found in the image
  // Pushes are planned when push.max_in_a_row > 0 (the station pushes where parts are found but
  // none can be grasped, or every grasp has failed).
  PushConfig push;
  double model_spacing_mm = 3.0;
  // Explaining away (rotational parts): rounds of clustering again the points that no found part
  // explains (within explained_mm of its surface), while a round finds new parts.
  int explain_rounds = 2;
  double explained_mm = 6.0;
  // A rotational part's pose that the depth image contradicts anywhere is also tried slid along
  // its axis, in steps of axial_slide_step_mm up to axial_slide_mm either way. 0: not tried.
  double axial_slide_mm = 30.0;
  double axial_slide_step_mm = 5.0;
  // A block (flat faces, no axis) that registration cannot explain is split into as many pieces
  // as the area it covers seen from above holds the block's largest face (counted on a grid of
  // block_count_cell_mm): first by the smooth surfaces of the depth image (neighbouring pixels
  // within surface_jump_mm of each other), then by k-means across the floor. Off: split in two.
  bool split_blocks = true;
  // Likewise a rotational part's cluster with no necks and no higher than the part lying, by the
  // part's outline seen across its axis, when it holds three or more (bobbins lying side by side
  // on the floor, touching). Off, or two: split in two.
  bool split_lying = true;
  double block_count_cell_mm = 4.0;
  double surface_jump_mm = 6.0;
};

PipelineOptions pipelineOptionsFrom(const StationConfig& config);

// One frame after segmentation: the bin and its floor, and what lies above the floor in the bin.
struct SceneView {
  Cloud::Ptr frame;                       // the whole frame, camera frame (mm)
  bool organized = false;                 // frame is the camera's image grid (NaN where no data)
  std::shared_ptr<const PixelRays> rays;  // the camera's, when organized
  Eigen::Vector4d floor = Eigen::Vector4d::Zero();  // n.p + d > 0 towards the camera
  std::optional<Pose> camera_T_bin;       // configured or found; absent: no bin
  Eigen::Vector2d bin_inner{0, 0};        // mm
  size_t region_points = 0;               // in the region of interest after the voxel grid
  // Above the floor inside the bin: outliers removed over the whole scene, unless above_image is
  // set (organized segmentation: the same points on the image's grid, outliers removed per cluster).
  Cloud::Ptr above;
  Cloud::Ptr above_image;
};

}  // namespace picker::perception
