#pragma once
// Digital I/O through a Modbus TCP remote I/O coupler (WAGO / Advantech style): the coupler's
// discrete inputs are our inputs, its coils our outputs. A poll thread keeps a cached image, so
// input()/setOutput() never block; losing the coupler shows as connected() == false, and the
// thread reconnects by itself.
#include <atomic>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

#include "core/config.hpp"
#include "io/dio/digital_io.hpp"

namespace picker {

class ModbusRemoteIo final : public DigitalIo {
 public:
  explicit ModbusRemoteIo(const DioConfig& config);
  ~ModbusRemoteIo() override;
  Status connect() override;  // starts polling; fails if the coupler does not answer in 1 s
  void disconnect() override;
  bool connected() const override { return connected_; }
  bool input(int channel) const override;
  void setOutput(int channel, bool value) override;
  bool output(int channel) const override;

 private:
  void run();
  DioConfig config_;
  int inputs_count_ = 1, outputs_count_ = 1;
  mutable std::mutex mutex_;
  std::vector<uint8_t> inputs_, outputs_;
  std::atomic<bool> connected_{false}, quit_{false};
  std::thread thread_;
};

}  // namespace picker
