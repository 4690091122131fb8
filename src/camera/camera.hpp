#pragma once
// Camera contract: connect() once (or again after a fault), then capture() from one thread at a
// time. capture() may block for up to the configured capture timeout; the supervisor calls it
// only from the perception worker, never from its own thread.
#include <cstdint>
#include <memory>
#include <vector>

#include "core/clock.hpp"
#include "core/config.hpp"
#include "core/error.hpp"
#include "core/guarded.hpp"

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

// A camera whose calls never throw: an exception in the driver is the Error (code kException) of
// the call that threw.
class GuardedCamera final : public Camera {
 public:
  explicit GuardedCamera(std::unique_ptr<Camera> camera) : camera_(std::move(camera)) {}
  Status connect() override { return guard_.call("connect", [&] { return camera_->connect(); }); }
  void disconnect() override { guard_.run("disconnect", [&] { camera_->disconnect(); }); }
  bool connected() const override {
    return guard_.call("connected", [&] { return camera_->connected(); }, [](const std::string&) { return false; });
  }
  Expected<DepthFrame> capture() override { return guard_.call("capture", [&] { return camera_->capture(); }); }

 private:
  std::unique_ptr<Camera> camera_;
  mutable ExceptionGuard guard_{"camera"};
};

}  // namespace picker
