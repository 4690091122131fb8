#include "camera/openni2_camera.hpp"

#include <OpenNI.h>

#include <atomic>
#include <cmath>
#include <limits>

#include "core/log.hpp"

namespace picker {
namespace {

// OpenNI2 is initialised once per process and never shut down: Debian 12's OpenNI2 2.2 crashes
// in a driver thread when OpenNI::shutdown() unloads the Dummy driver.
Status initOpenNi() {
  static const Status status = []() -> Status {
    if (openni::OpenNI::initialize() != openni::STATUS_OK)
      return Error{std::string("OpenNI2 initialisation failed: ") + openni::OpenNI::getExtendedError()};
    return success();
  }();
  return status;
}

std::string lastError() {
  const std::string e = openni::OpenNI::getExtendedError();
  return e.empty() ? "no detail from OpenNI2" : e;
}

std::string describeModes(const openni::SensorInfo& info) {
  std::string s;
  const auto& modes = info.getSupportedVideoModes();
  for (int i = 0; i < modes.getSize(); ++i) {
    if (!s.empty()) s += ", ";
    s += std::to_string(modes[i].getResolutionX()) + "x" + std::to_string(modes[i].getResolutionY()) + "@" +
         std::to_string(modes[i].getFps());
  }
  return s;
}

// Opens `uri` (empty: any device) and one started stream per requested sensor.
struct OpenDevice {
  openni::Device device;
  openni::VideoStream depth, ir;
  bool has_ir = false;
  bool frame_seen = false;  // a depth frame has been read since start

  Status open(const OpenNi2CameraConfig& c) {
    if (auto s = initOpenNi(); !s) return s;
    const char* uri = c.uri.empty() ? openni::ANY_DEVICE : c.uri.c_str();
    if (device.open(uri) != openni::STATUS_OK)
      return Error{"cannot open OpenNI2 device '" + (c.uri.empty() ? std::string("(first found)") : c.uri) +
                   "': " + lastError()};
    if (device.isFile()) {
      if (auto* pc = device.getPlaybackControl()) {
        pc->setRepeatEnabled(false);
        pc->setSpeed(-1.0f);  // frames as fast as they are read
      }
    }
    if (auto s = startStream(c, openni::SENSOR_DEPTH, depth, "depth"); !s) return s;
    if (c.ir) {
      if (!device.hasSensor(openni::SENSOR_IR)) return Error{"device " + std::string(device.getDeviceInfo().getUri()) + " has no IR sensor (camera.openni2.ir)"};
      if (auto s = startStream(c, openni::SENSOR_IR, ir, "IR"); !s) return s;
      has_ir = true;
    }
    return success();
  }

  Status startStream(const OpenNi2CameraConfig& c, openni::SensorType type, openni::VideoStream& stream,
                     const char* what) {
    if (!device.hasSensor(type)) return Error{std::string("device has no ") + what + " sensor"};
    if (c.width > 0 && !device.isFile()) {
      const auto* info = device.getSensorInfo(type);
      const auto& modes = info->getSupportedVideoModes();
      int chosen = -1;
      for (int i = 0; i < modes.getSize(); ++i) {
        const auto& m = modes[i];
        const bool depth_format = type != openni::SENSOR_DEPTH ||
                                  m.getPixelFormat() == openni::PIXEL_FORMAT_DEPTH_1_MM ||
                                  m.getPixelFormat() == openni::PIXEL_FORMAT_DEPTH_100_UM;
        if (m.getResolutionX() == c.width && m.getResolutionY() == c.height && m.getFps() == c.fps && depth_format) {
          chosen = i;
          break;
        }
      }
      if (chosen < 0)
        return Error{std::string("the ") + what + " sensor has no mode " + std::to_string(c.width) + "x" +
                     std::to_string(c.height) + "@" + std::to_string(c.fps) + " (it has " + describeModes(*info) + ")"};
      if (stream.create(device, type) != openni::STATUS_OK)
        return Error{std::string("cannot create the ") + what + " stream: " + lastError()};
      // Some drivers (Dummy, some Kinect V2 builds) refuse setVideoMode even for the mode they run.
      const auto current = stream.getVideoMode();
      const bool already = current.getResolutionX() == c.width && current.getResolutionY() == c.height &&
                           current.getFps() == c.fps && current.getPixelFormat() == modes[chosen].getPixelFormat();
      if (!already && stream.setVideoMode(modes[chosen]) != openni::STATUS_OK)
        return Error{std::string("cannot set the ") + what + " mode: " + lastError()};
    }
    if (!stream.isValid() && stream.create(device, type) != openni::STATUS_OK)
      return Error{std::string("cannot create the ") + what + " stream: " + lastError()};
    if (stream.start() != openni::STATUS_OK) return Error{std::string("cannot start the ") + what + " stream: " + lastError()};
    return success();
  }

  void close() {
    // Debian 12's Dummy driver crashes (later, in its frame thread) when a stream is stopped before
    // its first frame is out; let one frame through first. Costs nothing once frames flow.
    if (depth.isValid() && !frame_seen) {
      openni::VideoStream* streams[] = {&depth};
      int ready = -1;
      if (openni::OpenNI::waitForAnyStream(streams, 1, &ready, 200) == openni::STATUS_OK) {
        openni::VideoFrameRef f;
        depth.readFrame(&f);
      }
    }
    if (ir.isValid()) ir.stop();
    if (depth.isValid()) depth.stop();
    if (ir.isValid()) ir.destroy();
    if (depth.isValid()) depth.destroy();
    if (device.isValid()) device.close();
    has_ir = false;
  }
};

// Waits for a frame with a timeout (readFrame alone blocks for ever when none comes).
Status readFrame(openni::VideoStream& stream, openni::VideoFrameRef& frame, double timeout_ms, const char* what) {
  openni::VideoStream* streams[] = {&stream};
  int ready = -1;
  const int ms = static_cast<int>(std::ceil(timeout_ms));
  if (openni::OpenNI::waitForAnyStream(streams, 1, &ready, ms) != openni::STATUS_OK)
    return Error{std::string("no ") + what + " frame within " + std::to_string(ms) + " ms", ErrorCode::kTimeout};
  if (stream.readFrame(&frame) != openni::STATUS_OK || !frame.isValid())
    return Error{std::string("reading the ") + what + " frame failed: " + lastError()};
  return success();
}

std::vector<uint16_t> copyPixels(const openni::VideoFrameRef& f) {
  std::vector<uint16_t> out(static_cast<size_t>(f.getWidth()) * f.getHeight());
  const auto* base = static_cast<const uint8_t*>(f.getData());
  for (int v = 0; v < f.getHeight(); ++v) {
    const auto* row = reinterpret_cast<const uint16_t*>(base + static_cast<size_t>(v) * f.getStrideInBytes());
    std::copy(row, row + f.getWidth(), out.begin() + static_cast<std::ptrdiff_t>(v) * f.getWidth());
  }
  return out;
}

}  // namespace

struct OpenNi2Camera::Impl : openni::OpenNI::DeviceDisconnectedListener {
  Impl(OpenNi2Camera& owner) : owner_(owner) {}
  void onDeviceDisconnected(const openni::DeviceInfo* info) override {
    owner_.onDeviceDisconnected(info ? info->getUri() : "");
  }
  OpenNi2Camera& owner_;
  OpenNi2CameraConfig config;
  double timeout_ms = 2000;
  const Clock* clock = nullptr;
  bool have_calibrated = false;
  CameraIntrinsics calibrated;
  mutable std::mutex mutex;
  std::unique_ptr<OpenDevice> dev;
  // Read by the supervisor's tick and cleared by OpenNI2's event thread without the mutex, which
  // capture() holds while it waits for a frame (up to the capture timeout).
  std::atomic<bool> connected{false};
  bool listening = false;
  std::string uri;
  std::mutex uri_mutex;  // uri, for the event thread

  uint64_t sequence = 0;
};

OpenNi2Camera::OpenNi2Camera(const OpenNi2CameraConfig& config, double capture_timeout_ms, const Clock& clock,
                             const CameraIntrinsics* calibrated)
    : impl_(std::make_unique<Impl>(*this)) {
  impl_->config = config;
  impl_->timeout_ms = capture_timeout_ms;
  impl_->clock = &clock;
  if (calibrated) {
    impl_->have_calibrated = true;
    impl_->calibrated = *calibrated;
  }
}

OpenNi2Camera::~OpenNi2Camera() {
  disconnect();
  if (impl_->listening) openni::OpenNI::removeDeviceDisconnectedListener(impl_.get());
}

Status OpenNi2Camera::connect() {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  if (impl_->dev) impl_->dev->close();
  impl_->connected = false;
  auto dev = std::make_unique<OpenDevice>();
  if (auto s = dev->open(impl_->config); !s) {
    dev->close();
    return Error{"camera (openni2): " + s.error().message};
  }
  if (!impl_->listening) {
    openni::OpenNI::addDeviceDisconnectedListener(impl_.get());
    impl_->listening = true;
  }
  {
    std::lock_guard<std::mutex> uri_lock(impl_->uri_mutex);
    impl_->uri = dev->device.getDeviceInfo().getUri();
  }
  const auto mode = dev->depth.getVideoMode();
  log::info("camera", "openni2: " + impl_->uri + " depth " + std::to_string(mode.getResolutionX()) + "x" +
                          std::to_string(mode.getResolutionY()) + "@" + std::to_string(mode.getFps()) +
                          (dev->has_ir ? " + IR" : ""));
  impl_->dev = std::move(dev);
  impl_->connected = true;
  return success();
}

void OpenNi2Camera::disconnect() {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  if (impl_->dev) impl_->dev->close();
  impl_->dev.reset();
  impl_->connected = false;
}

bool OpenNi2Camera::connected() const { return impl_->connected; }

std::string OpenNi2Camera::uri() const {
  std::lock_guard<std::mutex> lock(impl_->uri_mutex);
  return impl_->uri;
}

void OpenNi2Camera::onDeviceDisconnected(const std::string& uri) {
  std::lock_guard<std::mutex> lock(impl_->uri_mutex);
  if (!impl_->connected || (!uri.empty() && uri != impl_->uri)) return;
  impl_->connected = false;
  log::error("camera", "openni2: device " + impl_->uri + " disconnected");
}

Expected<DepthFrame> OpenNi2Camera::capture() {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  if (!impl_->connected || !impl_->dev) return Error{"camera (openni2): not connected", ErrorCode::kDisconnected};
  auto& dev = *impl_->dev;
  openni::VideoFrameRef depth;
  if (auto s = readFrame(dev.depth, depth, impl_->timeout_ms, "depth"); !s) {
    Error e = prefixed("camera (openni2) " + impl_->uri + ": ", s.error());
    if (dev.device.isFile()) {  // the recording has ended
      impl_->connected = false;
      e.code = ErrorCode::kDisconnected;
    }
    return e;
  }
  const auto format = depth.getVideoMode().getPixelFormat();
  if (format != openni::PIXEL_FORMAT_DEPTH_1_MM && format != openni::PIXEL_FORMAT_DEPTH_100_UM)
    return Error{"camera (openni2): depth stream pixel format " + std::to_string(format) + " is not a depth format",
                 ErrorCode::kBadData};
  DepthFrame f;
  auto& k = f.intrinsics;
  k.width = depth.getWidth();
  k.height = depth.getHeight();
  if (impl_->have_calibrated && impl_->calibrated.width == k.width && impl_->calibrated.height == k.height) {
    k = impl_->calibrated;
  } else {
    const double hfov = dev.depth.getHorizontalFieldOfView(), vfov = dev.depth.getVerticalFieldOfView();
    if (!(hfov > 0.1 && hfov < 3.0 && vfov > 0.1 && vfov < 3.0))
      return Error{"camera (openni2) " + impl_->uri +
                   ": the device reports no field of view; give camera.calibration_file with intrinsics for " +
                   std::to_string(k.width) + "x" + std::to_string(k.height)};
    k.fx = k.width / (2.0 * std::tan(hfov / 2));
    k.fy = k.height / (2.0 * std::tan(vfov / 2));
    k.cx = (k.width - 1) / 2.0;
    k.cy = (k.height - 1) / 2.0;
    k.k1 = k.k2 = k.p1 = k.p2 = k.k3 = 0;
  }
  k.depth_unit_mm = format == openni::PIXEL_FORMAT_DEPTH_100_UM ? 0.1 : 1.0;
  dev.frame_seen = true;
  f.depth = copyPixels(depth);
  if (dev.has_ir) {
    openni::VideoFrameRef ir;
    if (auto s = readFrame(dev.ir, ir, impl_->timeout_ms, "IR"); !s)
      return prefixed("camera (openni2) " + impl_->uri + ": ", s.error());
    if (ir.getWidth() == k.width && ir.getHeight() == k.height &&
        ir.getVideoMode().getPixelFormat() == openni::PIXEL_FORMAT_GRAY16)
      f.intensity = copyPixels(ir);
  }
  f.stamp = impl_->clock->now();
  f.sequence = ++impl_->sequence;
  return f;
}

Expected<int> recordOni(const OpenNi2CameraConfig& config, const std::string& out_path, int frames,
                        double timeout_ms) {
  OpenDevice dev;
  if (auto s = dev.open(config); !s) {
    dev.close();
    return Error{"picker record: " + s.error().message};
  }
  openni::Recorder recorder;
  if (recorder.create(out_path.c_str()) != openni::STATUS_OK) {
    dev.close();
    return Error{"picker record: cannot create " + out_path + ": " + lastError()};
  }
  Status s = success();
  if (recorder.attach(dev.depth, false) != openni::STATUS_OK ||
      (dev.has_ir && recorder.attach(dev.ir, false) != openni::STATUS_OK))
    s = Error{"picker record: cannot attach the streams to the recorder: " + lastError()};
  if (s && recorder.start() != openni::STATUS_OK) s = Error{"picker record: cannot start recording: " + lastError()};
  int written = 0;
  for (; s && written < frames; ++written) {
    openni::VideoFrameRef f;
    if (auto r = readFrame(dev.depth, f, timeout_ms, "depth"); !r) {
      s = Error{"picker record: " + r.error().message};
      break;
    }
    dev.frame_seen = true;
    if (dev.has_ir && !readFrame(dev.ir, f, timeout_ms, "IR")) s = Error{"picker record: no IR frame"};
  }
  // Streams stop before the recorder goes: a driver thread may still be handing it a frame.
  dev.depth.stop();
  if (dev.has_ir) dev.ir.stop();
  recorder.stop();
  recorder.destroy();
  dev.close();
  if (!s) return s.error();
  return written;
}

}  // namespace picker
