#include "sim/conveyor_devices.hpp"

namespace picker::sim {

SimCamera2D::SimCamera2D(const FaultInjection& fault, const Clock& clock, std::shared_ptr<ConveyorCell> cell)
    : clock_(clock), cell_(std::move(cell)), faults_(fault) {}

Status SimCamera2D::connect() {
  if (auto s = faults_.onConnect("camera"); !s) return s;
  connected_ = true;
  return success();
}

Expected<ImageFrame> SimCamera2D::capture() {
  if (!connected_) return Error{"camera: not connected"};
  bool vanish = false;
  if (auto s = faults_.onOperation("camera", &vanish); !s) {
    if (vanish) connected_ = false;
    return s.error();
  }
  faults_.sleepLatency();
  ImageFrame f;
  f.stamp = clock_.now();
  f.sequence = ++sequence_;
  f.bgr = cell_->render(f.stamp, f.sequence).bgr;
  return f;
}

SimBeltDrive::SimBeltDrive(const FaultInjection& fault, const Clock& clock, std::shared_ptr<ConveyorCell> cell)
    : clock_(clock), cell_(std::move(cell)), faults_(fault) {}

Status SimBeltDrive::connect() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (auto s = faults_.onConnect("belt"); !s) return s;
  connected_ = true;
  fault_.clear();
  return success();
}

void SimBeltDrive::disconnect() {
  std::lock_guard<std::mutex> lock(mutex_);
  connected_ = false;
  commanded_ = 0;
  cell_->run(0);  // a drive without its controller stops
}

Status SimBeltDrive::run(double speed_mm_s) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!connected_) return Error{"belt: not connected"};
  bool vanish = false;
  if (auto s = faults_.onOperation("belt", &vanish); !s) {
    if (vanish) {
      connected_ = false;
      commanded_ = 0;
      cell_->run(0);
    } else {
      fault_ = s.error().message;
    }
    return s;
  }
  cell_->run(speed_mm_s);
  commanded_ = speed_mm_s;
  return success();
}

BeltStatus SimBeltDrive::status() {
  std::lock_guard<std::mutex> lock(mutex_);
  BeltStatus s;
  s.connected = connected_;
  s.fault = fault_;
  s.speed_mm_s = cell_->speed();
  s.running = connected_ && commanded_ != 0;
  s.travel_mm = cell_->travel(clock_.now());
  return s;
}

}  // namespace picker::sim
