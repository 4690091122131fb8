#pragma once
// Simulated backends of the 2D camera and the belt, over one ConveyorCell and the station clock.
#include <atomic>
#include <memory>
#include <mutex>

#include "camera/camera2d.hpp"
#include "core/config.hpp"
#include "core/fault_injection.hpp"
#include "io/belt/belt.hpp"
#include "sim/conveyor_cell.hpp"

namespace picker::sim {

class SimCamera2D final : public Camera2D {
 public:
  SimCamera2D(const FaultInjection& fault, const Clock& clock, std::shared_ptr<ConveyorCell> cell);
  Status connect() override;
  void disconnect() override { connected_ = false; }
  bool connected() const override { return connected_; }
  Expected<ImageFrame> capture() override;

 private:
  const Clock& clock_;
  std::shared_ptr<ConveyorCell> cell_;
  FaultInjector faults_;
  std::atomic<bool> connected_{false};
  uint64_t sequence_ = 0;
};

class SimBeltDrive final : public Belt {
 public:
  SimBeltDrive(const FaultInjection& fault, const Clock& clock, std::shared_ptr<ConveyorCell> cell);
  Status connect() override;
  void disconnect() override;
  Status run(double speed_mm_s) override;
  BeltStatus status() override;

 private:
  const Clock& clock_;
  std::shared_ptr<ConveyorCell> cell_;
  std::mutex mutex_;
  FaultInjector faults_;
  bool connected_ = false;
  std::string fault_;
  double commanded_ = 0;  // the speed last set
};

}  // namespace picker::sim
