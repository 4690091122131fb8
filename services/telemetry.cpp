#include "services/telemetry.hpp"

#include <chrono>

#include "io/dds/dds_link.hpp"

namespace picker {

struct TelemetryPublisher::Impl {
  std::string station;
  double period_ms = 500;
  dds::Entity participant, writer;
  std::chrono::steady_clock::time_point last{};
};

TelemetryPublisher::TelemetryPublisher() : impl_(std::make_unique<Impl>()) {}
TelemetryPublisher::~TelemetryPublisher() = default;

Expected<std::unique_ptr<TelemetryPublisher>> TelemetryPublisher::create(const StationConfig& config) {
  std::unique_ptr<TelemetryPublisher> t(new TelemetryPublisher());
  t->impl_->station = config.name;
  t->impl_->period_ms = config.telemetry.period_ms;
  auto p = dds::createParticipant(config.telemetry.domain_id, "telemetry");
  if (!p) return p.error();
  t->impl_->participant = std::move(p.value());
  auto w = dds::createWriter(t->impl_->participant, &picker_msgs_msg_dds__StationTelemetry__desc, kTelemetryTopic,
                             {.reliable = true, .depth = 1, .transient_local = true});
  if (!w) return Error{"telemetry: " + w.error().message};
  t->impl_->writer = std::move(w.value());
  return t;
}

void TelemetryPublisher::maybePublish(const Supervisor& sup) {
  auto& d = *impl_;
  const auto now = std::chrono::steady_clock::now();
  if (now - d.last < std::chrono::duration<double, std::milli>(d.period_ms)) return;
  d.last = now;
  const auto& c = sup.counters();
  const std::string state_name = packml::name(sup.state());
  const std::string stop_text = text(sup.stopReason());
  const std::string last_fault = sup.faults().entries().empty() ? "" : sup.faults().entries().back().text;
  picker_msgs_msg_dds__StationTelemetry_ m{};
  m.header.stamp = dds::nowStamp();
  m.header.frame_id = const_cast<char*>("base");
  m.station = const_cast<char*>(d.station.c_str());
  m.state = static_cast<uint8_t>(sup.state());
  m.state_name = const_cast<char*>(state_name.c_str());
  m.stop_reason = static_cast<uint16_t>(sup.stopReason());
  m.stop_text = const_cast<char*>(stop_text.c_str());
  m.parts_placed = c.parts_placed;
  m.picks_failed = c.parts_failed;
  m.cycles = c.cycles;
  m.last_cycle_s = c.last_cycle_ms / 1000.0;
  m.last_perception_s = c.last_perception_ms / 1000.0;
  m.last_grasp = dds::toMsg(c.last_grasp);
  m.tcp = dds::toMsg(sup.robotStatus().base_T_tcp);
  m.last_fault = const_cast<char*>(last_fault.c_str());
  dds::write(d.writer, &m, kTelemetryTopic);
}

}  // namespace picker
