#pragma once
// Saved scans for diagnosis: one folder per scan (depth.png, camera.yaml, result.json,
// annotated.png, reason.txt) under a bounded parent folder; the oldest go first.
#include <string>

#include "perception/recognition.hpp"
#include "perception/scan_archive.hpp"

namespace picker::perception {

class FolderScanArchive final : public ScanArchive {
 public:
  // `models` (may be null: pictures without outlines) indexed as the config's parts.
  FolderScanArchive(std::string folder, int max_scans, const std::vector<PartModel>* models, double stroke_mm);
  Expected<std::string> save(const std::string& reason, const DepthFrame& frame,
                             const PerceptionResult* result, int part_index) override;

 private:
  void prune();
  std::string folder_;
  int max_scans_;
  const std::vector<PartModel>* models_;
  double stroke_mm_;
  uint64_t counter_ = 0;
};

}  // namespace picker::perception
