#pragma once
// Camera backend `openni2`: any OpenNI2 device (PrimeSense, Xtion, Orbbec; Kinect V2 through
// libfreenect2's OpenNI2 driver), OpenNI2's Dummy device, or an .oni recording, by URI.
// Intrinsics: fx, fy from the stream's field of view and cx, cy at the image centre, unless the
// station's calibration file gave intrinsics for this image size (then those).
// A device unplugged during a run is reported by OpenNI2's disconnect event: connected() turns
// false at once (it never waits for a capture in progress) and the supervisor aborts with
// CameraLost; connect() (Reset) opens it again and re-applies the configured mode.
#include <memory>
#include <mutex>
#include <string>

#include "camera/camera.hpp"

namespace picker {

class OpenNi2Camera final : public Camera {
 public:
  // `calibrated`: intrinsics to use when the stream's image size matches; may be null.
  OpenNi2Camera(const OpenNi2CameraConfig& config, double capture_timeout_ms, const Clock& clock,
                const CameraIntrinsics* calibrated);
  ~OpenNi2Camera() override;
  Status connect() override;
  void disconnect() override;
  bool connected() const override;
  Expected<DepthFrame> capture() override;

  // What OpenNI2's disconnect listener calls for the device with this URI.
  void onDeviceDisconnected(const std::string& uri);
  std::string uri() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// `picker record`: `frames` depth frames (and IR with `ir`) from a live device into an .oni file
// through OpenNI2's Recorder. Returns the frames written.
Expected<int> recordOni(const OpenNi2CameraConfig& config, const std::string& out_path, int frames,
                        double timeout_ms);

}  // namespace picker
