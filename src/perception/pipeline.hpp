#pragma once
// The perception pipeline composed from its stages by options. Implements the supervisor's
// Perception interface; `picker perceive` runs the same object.
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "perception/cloud_stages.hpp"
#include "perception/feature_recognition.hpp"
#include "perception/perception.hpp"
#include "perception/recognition.hpp"

namespace picker::perception {

struct PipelineOptions {
  PerceptionConfig perception;
  GripperConfig gripper;
  double approach_mm = 100.0;
  // The tool's orientation (base frame) the robot comes from and goes back to: the first place
  // pose. Of grasps equally good, the one the wrist turns least to reach is taken.
  std::optional<Eigen::Matrix3d> base_R_tool;
  std::optional<BinConfig> bin;  // absent: the bin is found in the image
  // Pushes are planned where parts are found but none can be grasped, when push.max_in_a_row > 0.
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
  double block_count_cell_mm = 4.0;
  double surface_jump_mm = 6.0;
};

PipelineOptions pipelineOptionsFrom(const StationConfig& config);
FeatureOptions featureOptionsFrom(const PerceptionConfig& p);

class Pipeline final : public Perception {
 public:
  // The only ways to make one: each builds what options.perception.method needs for every model
  // (the features method's descriptors), so a bad or mismatched model is an error here, never a
  // fault later.
  static Expected<std::unique_ptr<Pipeline>> create(const PipelineOptions& options,
                                                    const std::vector<PartConfig>& parts);
  static Expected<std::unique_ptr<Pipeline>> create(const PipelineOptions& options, std::vector<PartModel> models);

  Expected<PerceptionResult> perceive(const DepthFrame& frame, const Pose& base_T_camera,
                                      int part_index) override;
  // From a cloud already in the camera frame (mm), e.g. a PCD file. rays: the camera's, when the
  // cloud is its organized image (perceive's); found parts with a flat face are then refined
  // against that face's outline in it (perception.face_fit).
  Expected<PerceptionResult> perceiveCloud(Cloud::Ptr cloud, const Pose& base_T_camera, int part_index,
                                           bool organized, std::shared_ptr<const PixelRays> rays = nullptr);
  const std::vector<PartModel>& models() const { return models_; }

 private:
  Pipeline(PipelineOptions options, std::vector<PartModel> models, std::vector<FeatureModel> features);
  // Grasps for the found objects, the objects put in grasp priority, the reason when none.
  void finishWithGrasps(PerceptionResult& result, const PartModel& model, const Cloud& scene, const Pose& base_T_camera,
                        const std::optional<Pose>& camera_T_bin, const Eigen::Vector2d& bin_inner,
                        const std::string& none_reason) const;
  PipelineOptions options_;
  std::mutex rays_mutex_;
  std::shared_ptr<const PixelRays> rays_;  // the last camera's pixel rays, kept between frames
  std::vector<PartModel> models_;
  std::vector<FeatureModel> features_;  // method features: one per model
};

}  // namespace picker::perception
