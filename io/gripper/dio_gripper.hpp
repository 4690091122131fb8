#pragma once
// Gripper backend `dio`: a pneumatic gripper on the station's DigitalIo. Output valve_close
// closes it; valve_open (when wired: a double solenoid) opens it, else the spring does when
// valve_close drops. Input part_present says a part is between the fingers. A move is done after
// close_time_ms; closed with part_present is Holding, closed without it ClosedEmpty.
#include <mutex>

#include "core/clock.hpp"
#include "core/config.hpp"
#include "io/dio/digital_io.hpp"
#include "io/gripper/gripper.hpp"

namespace picker {

class DioGripper final : public Gripper {
 public:
  DioGripper(const GripperConfig& config, const DioConfig& dio_config, DigitalIo& dio, const Clock& clock);
  Status connect() override;
  void disconnect() override;
  Status open() override;
  Status close() override;
  GripperStatus status() override;

 private:
  Status command(bool close);
  GripperConfig config_;
  DigitalIo& dio_;
  const Clock& clock_;
  int valve_close_ = -1, valve_open_ = -1, part_present_ = -1;
  std::mutex mutex_;
  bool connected_ = false;
  bool closing_ = false;
  bool commanded_ = false;
  TimePoint done_at_{};
};

}  // namespace picker
