#pragma once
// camera.yaml: width, height, fx, fy, cx, cy, depth_unit_mm, optional k1 k2 p1 p2 k3. The file
// that travels with a depth PNG (scene folders, saved scans, `picker perceive --camera`).
#include <string>

#include "core/config.hpp"
#include "core/error.hpp"

namespace picker {

Expected<CameraIntrinsics> readCameraYaml(const std::string& path);
Status writeCameraYaml(const std::string& path, const CameraIntrinsics& k);

}  // namespace picker
