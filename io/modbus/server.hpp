#pragma once
// Modbus TCP server: one owning thread, a poll loop over every connection with its own receive
// buffer (a half-sent frame never stalls the others), each request checked before libmodbus
// builds the reply. Serves the PlcImage.
#include <atomic>
#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "core/config.hpp"
#include "core/error.hpp"
#include "core/ipv4_net.hpp"
#include "io/modbus/frame_validator.hpp"
#include "io/modbus/plc_image.hpp"

namespace picker::plc {

struct ServerStats {
  std::atomic<uint64_t> accepted{0}, refused{0}, dropped_broken{0}, dropped_idle{0}, dropped_partial{0},
      closed{0}, requests{0}, exceptions{0}, ignored{0}, refused_writes{0}, restarts{0};
  std::atomic<int> open{0};
};

class ModbusServer {
 public:
  ModbusServer(const PlcConfig& config, PlcImage& image, WriteLimits limits);
  ~ModbusServer();
  ModbusServer(const ModbusServer&) = delete;
  ModbusServer& operator=(const ModbusServer&) = delete;

  // Binds and listens (errors returned here, before the thread starts), then serves.
  Status start();
  void stop();
  int port() const { return port_; }
  const ServerStats& stats() const { return stats_; }

 private:
  struct Impl;
  struct Connection;
  // Why a connection goes, and the count it goes to.
  struct Drop {
    std::atomic<uint64_t>* counter;
    std::string why;
  };
  using Instant = std::chrono::steady_clock::time_point;
  void run();
  void serve();
  // One pass of serve(), in its order.
  void publishStatus();
  std::optional<Drop> readAndAnswer(Connection& c, Instant now);
  void answer(Connection& c, const uint8_t* frame, size_t length);
  void expireConnections(Instant now);
  void acceptConnections(Instant now);
  void dropConnection(size_t index, std::atomic<uint64_t>& counter, const std::string& why);
  PlcConfig config_;
  PlcImage& image_;
  ValidatorConfig validator_;
  std::vector<Ipv4Net> allowed_, writers_;
  std::unique_ptr<Impl> impl_;
  std::thread thread_;
  std::atomic<bool> quit_{false};
  int port_ = 0;
  ServerStats stats_;
};

}  // namespace picker::plc
