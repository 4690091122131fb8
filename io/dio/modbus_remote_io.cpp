#include "io/dio/modbus_remote_io.hpp"

#include <modbus/modbus.h>

#include <cerrno>
#include <chrono>

#include "core/log.hpp"
#include "io/modbus/modbus_handle.hpp"
#include "io/modbus/modbus_poller.hpp"

namespace picker {

ModbusRemoteIo::ModbusRemoteIo(const DioConfig& config) : config_(config) {
  for (const auto& [name, ch] : config.inputs) inputs_count_ = std::max(inputs_count_, ch + 1);
  for (const auto& [name, ch] : config.outputs) outputs_count_ = std::max(outputs_count_, ch + 1);
  inputs_.assign(static_cast<size_t>(inputs_count_), 0);
  outputs_.assign(static_cast<size_t>(outputs_count_), 0);
}

ModbusRemoteIo::~ModbusRemoteIo() { disconnect(); }

Status ModbusRemoteIo::connect() {
  return startPoller(thread_, quit_, connected_, "dio", "remote I/O poller", [this] { run(); },
                     "dio: remote I/O coupler " + config_.remote_address + ":" + std::to_string(config_.remote_port));
}

void ModbusRemoteIo::disconnect() {
  quit_ = true;
  if (thread_.joinable()) thread_.join();
  connected_ = false;
}

bool ModbusRemoteIo::input(int channel) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return channel >= 0 && channel < inputs_count_ && inputs_[static_cast<size_t>(channel)];
}

void ModbusRemoteIo::setOutput(int channel, bool value) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (channel >= 0 && channel < outputs_count_) outputs_[static_cast<size_t>(channel)] = value ? 1 : 0;
}

bool ModbusRemoteIo::output(int channel) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return channel >= 0 && channel < outputs_count_ && outputs_[static_cast<size_t>(channel)];
}

void ModbusRemoteIo::run() {
  plc::ModbusConnection ctx;
  const auto period = std::chrono::duration<double, std::milli>(config_.poll_ms);
  std::vector<uint8_t> in(static_cast<size_t>(inputs_count_)), out;
  auto next_try = std::chrono::steady_clock::now();
  while (!quit_) {
    if (!ctx) {
      if (std::chrono::steady_clock::now() < next_try) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        continue;
      }
      auto c = plc::connectTcp(config_.remote_address, config_.remote_port, config_.remote_unit_id,
                               std::chrono::milliseconds(200));
      if (!c) {
        next_try = std::chrono::steady_clock::now() + std::chrono::milliseconds(500);
        continue;
      }
      ctx = std::move(c.value());
      log::info("dio", "remote I/O coupler " + config_.remote_address + " connected");
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      out = outputs_;
    }
    const bool ok = modbus_read_input_bits(ctx.get(), 0, inputs_count_, in.data()) == inputs_count_ &&
                    modbus_write_bits(ctx.get(), 0, outputs_count_, out.data()) == outputs_count_;
    if (!ok) {
      log::error("dio", std::string("remote I/O coupler lost: ") + modbus_strerror(errno));
      connected_ = false;
      ctx.reset();
      next_try = std::chrono::steady_clock::now() + std::chrono::milliseconds(500);
      continue;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      inputs_ = in;
    }
    connected_ = true;
    std::this_thread::sleep_for(period);
  }
}

}  // namespace picker
