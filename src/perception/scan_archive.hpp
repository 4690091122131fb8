#pragma once
// Saves a scan for diagnosis (failed grasp, perception error, empty result).
#include <string>

#include "camera/camera.hpp"
#include "perception/perception.hpp"

namespace picker {

class ScanArchive {
 public:
  virtual ~ScanArchive() = default;
  // Returns the folder written, or an error. `part_index` is the recipe the scan looked for (the
  // model its picture is drawn with).
  virtual Expected<std::string> save(const std::string& reason, const DepthFrame& frame,
                                     const PerceptionResult* result, int part_index) = 0;
};

}  // namespace picker
