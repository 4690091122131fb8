#pragma once
// A scene as a folder, so that a bad case is reproducible and can be shared:
// depth.png (uint16, depth_unit_mm), intensity.png, camera.yaml, truth.json (each part's pose in
// the camera and base frames and its visible fraction).
#include <string>
#include <vector>

#include "core/error.hpp"
#include "sim/sim_cell.hpp"

namespace picker::sim {

Status saveScene(const std::string& folder, SimCell& cell, const RenderOutput& frame, uint64_t seed,
                 const std::string& scenario);
// Loads truth.json into the cell (part poses), for replaying a saved case.
Status loadSceneTruth(const std::string& folder, SimCell& cell);

}  // namespace picker::sim
