#pragma once
// Recognition by clusters (perception.method pca_icp): what lies above the floor is clustered and
// each cluster registered against the part model (registerCluster: PCA coarse, ICP fine). A
// cluster no pose explains may be parts touching: it is split where they join and its pieces tried.
// For rotational parts, the points no found part explains are clustered again and tried, while a
// round finds new parts (explaining away).
#include <vector>

#include "perception/perception.hpp"
#include "perception/pipeline_options.hpp"
#include "perception/recognition.hpp"

namespace picker::perception {

struct ClusterRecognition {
  std::vector<Cloud::Ptr> clusters;         // above the floor, as first clustered
  std::vector<Cloud::Ptr> object_clusters;  // per found part: the points it was registered on
  RegistrationOptions registration;         // as the parts were registered, the scene's cells with it
};

// A pose registration found that explains its cluster well enough to be a part
// (perception.min_fitness, min_coverage, max_rmse_mm).
bool acceptablePose(const PerceptionConfig& po, const RegistrationResult& r);

// The parts found in scene.above (or scene.above_image), added to result.objects, with their
// stages' times in result.timing_ms.
ClusterRecognition recognizeClusters(const SceneView& scene, const PartModel& model, const PipelineOptions& options,
                                     PerceptionResult& result);

}  // namespace picker::perception
