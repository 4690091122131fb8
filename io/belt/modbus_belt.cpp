#include "io/belt/modbus_belt.hpp"

#include <modbus/modbus.h>

#include <cerrno>
#include <cmath>

#include "core/log.hpp"
#include "io/modbus/modbus_handle.hpp"
#include "io/modbus/modbus_poller.hpp"
#include "io/modbus/word_codec.hpp"

namespace picker {

ModbusBelt::ModbusBelt(const ModbusBeltConfig& config) : config_(config) {}

ModbusBelt::~ModbusBelt() { disconnect(); }

Status ModbusBelt::connect() {
  return startPoller(thread_, quit_, connected_, "belt", "belt drive poller", [this] { poll(); },
                     "belt: drive " + config_.address + ":" + std::to_string(config_.port));
}

void ModbusBelt::disconnect() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    commanded_mm_s_ = 0;  // the poller's last exchange stops the belt
  }
  quit_ = true;
  if (thread_.joinable()) thread_.join();
  connected_ = false;
}

Status ModbusBelt::run(double speed_mm_s) {
  if (speed_mm_s < 0) return Error{"belt: runs forward only (asked " + std::to_string(speed_mm_s) + " mm/s)"};
  // Under the lock the poller takes to mark the drive lost: a speed set is never one from before.
  std::lock_guard<std::mutex> lock(mutex_);
  if (!connected_) return Error{"belt: drive " + config_.address + " not connected"};
  commanded_mm_s_ = speed_mm_s;
  return success();
}

BeltStatus ModbusBelt::status() {
  std::lock_guard<std::mutex> lock(mutex_);
  BeltStatus s;
  s.connected = connected_;
  s.running = s.connected && commanded_mm_s_ != 0;
  s.speed_mm_s = speed_mm_s_;
  s.travel_mm = travel_mm_;
  if (fault_on_) s.fault = "drive fault (discrete input " + std::to_string(config_.fault_input) + " on)";
  return s;
}

struct ModbusBelt::Link {
  plc::ModbusConnection ctx;
  std::chrono::steady_clock::time_point next_try = std::chrono::steady_clock::now();
  bool have_count = false;
  uint32_t last_count = 0;
  std::chrono::steady_clock::time_point last_at = std::chrono::steady_clock::now();
};

void ModbusBelt::poll() {
  Link link;
  const auto period = std::chrono::duration<double, std::milli>(config_.poll_ms);
  forget();  // also after an exception restarted this poller
  while (!quit_) {
    if (!link.ctx && !reconnect(link)) continue;
    double speed = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      speed = commanded_mm_s_;
    }
    if (!exchange(link, speed)) continue;
    if (!connected_) {
      std::lock_guard<std::mutex> lock(mutex_);
      connected_ = true;
    }
    std::this_thread::sleep_for(period);
  }
  if (link.ctx) exchange(link, 0);  // leaving: the belt stops
}

bool ModbusBelt::reconnect(Link& link) {
  if (std::chrono::steady_clock::now() < link.next_try) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    return false;
  }
  auto c = plc::connectTcp(config_.address, config_.port, config_.unit_id,
                           std::chrono::microseconds(std::lround(config_.response_timeout_ms * 1000)));
  if (!c) {
    link.next_try = std::chrono::steady_clock::now() + std::chrono::milliseconds(500);
    return false;
  }
  link.ctx = std::move(c.value());
  log::info("belt", "belt drive " + config_.address + ":" + std::to_string(config_.port) + " connected");
  return true;
}

bool ModbusBelt::exchange(Link& link, double speed) {
  modbus_t* ctx = link.ctx.get();
  const long units = std::min(65535L, std::lround(speed * config_.speed_units_per_mm_s));
  uint16_t words[2];
  uint8_t fault = 0;
  const char* failed = modbus_write_bit(ctx, config_.run_coil, speed != 0) != 1 ? "run coil"
                       : modbus_write_register(ctx, config_.speed_register, static_cast<uint16_t>(units)) != 1
                           ? "speed register"
                       : modbus_read_input_registers(ctx, config_.encoder_register, 2, words) != 2 ? "encoder"
                       : config_.fault_input >= 0 && modbus_read_input_bits(ctx, config_.fault_input, 1, &fault) != 1
                           ? "fault input"
                           : nullptr;
  if (failed) {
    lost(link, failed);
    return false;
  }
  const uint32_t count = plc::decodeU32(words, config_.encoder_word_order);
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard<std::mutex> lock(mutex_);
  if (link.have_count) {
    // Signed difference: a 32-bit counter wraps; the belt never moves 2^31 counts in one poll.
    const double mm = static_cast<int32_t>(count - link.last_count) / config_.counts_per_mm;
    travel_mm_ += mm;
    const double dt = std::chrono::duration<double>(now - link.last_at).count();
    if (dt > 0) speed_mm_s_ += (mm / dt - speed_mm_s_) * std::min(1.0, dt / 0.1);  // about 100 ms of smoothing
  }
  link.have_count = true;
  link.last_count = count;
  link.last_at = now;
  fault_on_ = fault != 0;
  return true;
}

void ModbusBelt::lost(Link& link, const char* what) {
  log::error("belt", std::string("belt drive lost (") + what + "): " + modbus_strerror(errno));
  forget();
  link.ctx.reset();
  link.have_count = false;
  link.next_try = std::chrono::steady_clock::now() + std::chrono::milliseconds(500);
}

// A drive found again does not start by itself: it runs when told to, after the station's Reset.
void ModbusBelt::forget() {
  std::lock_guard<std::mutex> lock(mutex_);
  connected_ = false;
  commanded_mm_s_ = 0;
  speed_mm_s_ = 0;
}

}  // namespace picker
