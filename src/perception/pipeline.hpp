#pragma once
// The perception pipeline composed from its stages by options. Implements the supervisor's
// Perception interface; `picker perceive` runs the same object.
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "perception/cloud_stages.hpp"
#include "perception/cluster_recognition.hpp"
#include "perception/feature_recognition.hpp"
#include "perception/perception.hpp"
#include "perception/pipeline_options.hpp"
#include "perception/recognition.hpp"
#include "perception/verification.hpp"

namespace picker::perception {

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
  // The stages, in the order perceiveCloud runs them.
  Expected<bool> segment(SceneView& scene, const Pose& base_T_camera, PerceptionResult& result) const;
  bool findFloor(SceneView& scene, const Cloud& roi, PerceptionResult& result) const;
  void aboveFloor(SceneView& scene, const Cloud& roi, const Cloud::Ptr& roi_image, PerceptionResult& result) const;
  Expected<std::string> recognizeFeatures(const SceneView& scene, const PartModel& model, int part_index,
                                          PerceptionResult& result) const;
  void fitFaces(const SceneView& scene, const PartModel& model, PerceptionResult& result) const;
  void layOnFloor(const SceneView& scene, const PartModel& model, PerceptionResult& result) const;
  void verify(const SceneView& scene, const PartModel& model, const ClusterRecognition& found,
              PerceptionResult& result) const;
  FreeSpaceResult slideAlongAxis(const SceneView& scene, const PartModel& model, const Cloud& cluster,
                                 const RegistrationOptions& ro, const FreeSpaceOptions& fso, FreeSpaceResult check,
                                 PerceivedPart& p) const;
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
