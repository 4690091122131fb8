#pragma once
// A Modbus TCP device played by libmodbus's own receive/reply loop on a thread: one client at a
// time, a mapping of 16 coils, discrete inputs, holding and input registers. `before` runs on each
// request before the reply (to set what the device reports), `after` after it (to see what was
// written). stop() and start() take it away and bring it back on the same port.
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <sys/select.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <functional>
#include <thread>

#include "io/modbus/modbus_handle.hpp"

namespace picker::test {

class ModbusDeviceDouble {
 public:
  using Hook = std::function<void(modbus_mapping_t*)>;
  ModbusDeviceDouble(int port, Hook before, Hook after) : port_(port), before_(std::move(before)), after_(std::move(after)) {
    start();
  }
  ~ModbusDeviceDouble() { stop(); }
  void start() {
    quit_ = false;
    ctx_.reset(modbus_new_tcp("127.0.0.1", port_));
    map_.reset(modbus_mapping_new(16, 16, 16, 16));
    before_(map_.get());
    listen_ = modbus_tcp_listen(ctx_.get(), 4);
    ASSERT_GE(listen_, 0);
    thread_ = std::thread([this] {
      int client = -1;
      while (!quit_) {
        fd_set set;
        FD_ZERO(&set);
        FD_SET(listen_, &set);
        if (client >= 0) FD_SET(client, &set);
        timeval tv{0, 20000};
        if (select(std::max(listen_, client) + 1, &set, nullptr, nullptr, &tv) <= 0) continue;
        if (FD_ISSET(listen_, &set)) {
          if (client >= 0) close(client);
          client = modbus_tcp_accept(ctx_.get(), &listen_);
        } else if (client >= 0 && FD_ISSET(client, &set)) {
          uint8_t q[MODBUS_TCP_MAX_ADU_LENGTH];
          modbus_set_socket(ctx_.get(), client);
          const int n = modbus_receive(ctx_.get(), q);
          if (n > 0) {
            before_(map_.get());
            modbus_reply(ctx_.get(), q, n, map_.get());
            after_(map_.get());
          } else if (n < 0) {
            close(client);
            client = -1;
          }
        }
      }
      if (client >= 0) close(client);
    });
  }
  void stop() {
    quit_ = true;
    if (thread_.joinable()) thread_.join();
    if (listen_ >= 0) close(listen_);
    listen_ = -1;
    map_.reset();
    ctx_.reset();
  }

 private:
  int port_;
  Hook before_, after_;
  plc::ModbusContext ctx_;
  plc::ModbusMapping map_;
  int listen_ = -1;
  std::thread thread_;
  std::atomic<bool> quit_{false};
};

// True once `pred` holds, checked every 5 ms for up to `ms`.
inline bool eventually(const std::function<bool()>& pred, int ms = 2000) {
  for (int i = 0; i < ms / 5; ++i) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

}  // namespace picker::test
