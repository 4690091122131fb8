#pragma once
// Ray-cast depth (Embree) with the Kinect V2 noise model of Fankhauser et al. 2015:
// axial sigma(z, theta) = 1.5 - 0.5 z + 0.3 z^2 + 0.1 z^1.5 theta^2 / (pi/2 - theta)^2 mm (z in m),
// lateral sigma = 0.8 + 0.035 theta / (pi/2 - theta) px; no data past a grazing angle or out of
// range; flying pixels at depth discontinuities; random dropouts. Every effect is switchable.
#include <memory>
#include <vector>

#include "core/config.hpp"
#include "core/mesh.hpp"
#include "core/pose.hpp"

namespace picker::sim {

struct RenderInstance {
  const TriangleMesh* mesh = nullptr;
  Pose base_T_mesh = Pose::Identity();
  int label = -1;       // written into the label image (part index; -1 for the bin and table)
  float albedo = 0.8f;  // for the intensity image
  // A printed chessboard on the mesh's z = max face: squares of this size (mm) in the mesh x-y
  // plane, `checker_cols` x `checker_rows` squares centred on the origin, white around them.
  double checker_mm = 0;
  int checker_cols = 0, checker_rows = 0;
};

struct RenderOutput {
  int width = 0, height = 0;
  std::vector<float> depth_mm;     // z-depth, 0 = no data
  std::vector<uint16_t> depth;     // quantised in depth_unit_mm
  std::vector<uint16_t> intensity; // IR-like
  std::vector<int16_t> label;      // which instance each pixel sees, -1 none
};

// Axial and lateral noise of the model, for tests and documentation.
double kinectAxialSigmaMm(double z_m, double theta_rad);
double kinectLateralSigmaPx(double theta_rad);

class DepthRenderer {
 public:
  DepthRenderer();
  ~DepthRenderer();
  DepthRenderer(const DepthRenderer&) = delete;
  DepthRenderer& operator=(const DepthRenderer&) = delete;

  void setScene(const std::vector<RenderInstance>& instances, const Pose& base_T_camera);
  RenderOutput render(const CameraIntrinsics& k, double min_range_mm, double max_range_mm,
                      const DepthNoiseConfig& noise, bool noisy, uint64_t frame_seed) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace picker::sim
