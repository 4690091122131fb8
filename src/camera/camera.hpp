#pragma once
// Camera contract: connect() once (or again after a fault), then capture() from one thread at a
// time. capture() may block for up to the configured capture timeout; the supervisor calls it
// only from the perception worker, never from its own thread.
#include <cstdint>
#include <vector>

#include "core/clock.hpp"
#include "core/config.hpp"
#include "core/error.hpp"

namespace picker {

struct DepthFrame {
  CameraIntrinsics intrinsics;
  std::vector<uint16_t> depth;      // row-major, depth_unit_mm per count, 0 = no data
  std::vector<uint16_t> intensity;  // optional IR-like image, same size, or empty
  TimePoint stamp{};
  uint64_t sequence = 0;
  uint16_t at(int u, int v) const { return depth[static_cast<size_t>(v) * intrinsics.width + u]; }
};

class Camera {
 public:
  virtual ~Camera() = default;
  Camera() = default;
  Camera(const Camera&) = delete;
  Camera& operator=(const Camera&) = delete;

  virtual Status connect() = 0;
  virtual void disconnect() = 0;
  virtual bool connected() const = 0;
  virtual Expected<DepthFrame> capture() = 0;
};

}  // namespace picker
