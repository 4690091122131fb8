#pragma once
// Station telemetry on DDS (telemetry.dds): state, stop reason, counters, last poses and the last
// fault, every telemetry.period_ms on rt/picker/telemetry, one sample per station (the
// `station` field tells stations apart), so a line controller can watch many at once.
#include <memory>

#include "core/config.hpp"
#include "supervisor/supervisor.hpp"

namespace picker {

constexpr const char* kTelemetryTopic = "rt/picker/telemetry";

class TelemetryPublisher {
 public:
  static Expected<std::unique_ptr<TelemetryPublisher>> create(const StationConfig& config);
  ~TelemetryPublisher();
  // Publishes when the period has passed since the last sample; call from the supervisor's thread.
  void maybePublish(const Supervisor& supervisor);

 private:
  TelemetryPublisher();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace picker
