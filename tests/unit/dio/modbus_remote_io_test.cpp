// The remote I/O backend against a libmodbus server playing the coupler, including the coupler
// going away and coming back.
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <sys/select.h>
#include <unistd.h>

#include <atomic>
#include <thread>

#include "io/dio/modbus_remote_io.hpp"

namespace picker {
namespace {

// A coupler: 16 discrete inputs, 16 coils, served by libmodbus's own receive/reply loop.
class Coupler {
 public:
  explicit Coupler(int port) : port_(port) { start(); }
  ~Coupler() { stop(); }
  void start() {
    quit_ = false;
    ctx_ = modbus_new_tcp("127.0.0.1", port_);
    map_ = modbus_mapping_new(16, 16, 0, 0);
    for (int i = 0; i < 16; ++i) map_->tab_input_bits[i] = inputs_[i];
    listen_ = modbus_tcp_listen(ctx_, 4);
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
          client = modbus_tcp_accept(ctx_, &listen_);
        } else if (client >= 0 && FD_ISSET(client, &set)) {
          uint8_t q[MODBUS_TCP_MAX_ADU_LENGTH];
          modbus_set_socket(ctx_, client);
          const int n = modbus_receive(ctx_, q);
          if (n > 0) {
            for (int i = 0; i < 16; ++i) map_->tab_input_bits[i] = inputs_[i];
            modbus_reply(ctx_, q, n, map_);
            for (int i = 0; i < 16; ++i) coils_[i] = map_->tab_bits[i];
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
    if (map_) modbus_mapping_free(map_);
    map_ = nullptr;
    if (ctx_) modbus_free(ctx_);
    ctx_ = nullptr;
  }
  std::atomic<uint8_t> inputs_[16] = {};
  std::atomic<uint8_t> coils_[16] = {};

 private:
  int port_;
  modbus_t* ctx_ = nullptr;
  modbus_mapping_t* map_ = nullptr;
  int listen_ = -1;
  std::thread thread_;
  std::atomic<bool> quit_{false};
};

bool eventually(const std::function<bool()>& pred, int ms = 2000) {
  for (int i = 0; i < ms / 5; ++i) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

TEST(ModbusRemoteIo, MirrorsTheCouplerAndSurvivesItGoingAway) {
  const int port = 21000 + getpid() % 1000;
  Coupler coupler(port);
  DioConfig c;
  c.backend = "modbus-remote-io";
  c.remote_port = port;
  c.inputs = {{"start", 0}, {"estop", 3}};
  c.outputs = {{"ready", 0}, {"fault", 2}};
  c.poll_ms = 5;
  ModbusRemoteIo io(c);
  coupler.inputs_[3] = 1;
  ASSERT_TRUE(io.connect());
  EXPECT_TRUE(eventually([&] { return io.input(3); }));
  EXPECT_FALSE(io.input(0));
  coupler.inputs_[0] = 1;
  EXPECT_TRUE(eventually([&] { return io.input(0); }));
  io.setOutput(2, true);
  EXPECT_TRUE(eventually([&] { return coupler.coils_[2] == 1; }));
  EXPECT_EQ(coupler.coils_[0], 0);
  // The coupler goes away: reported within a second.
  coupler.stop();
  EXPECT_TRUE(eventually([&] { return !io.connected(); }, 1000));
  // ... and comes back: reconnected by the poll thread.
  coupler.start();
  EXPECT_TRUE(eventually([&] { return io.connected(); }, 3000));
  EXPECT_TRUE(eventually([&] { return coupler.coils_[2] == 1; }));
  io.disconnect();
}

TEST(ModbusRemoteIo, ConnectFailsWhenNothingAnswers) {
  DioConfig c;
  c.remote_port = 1;  // nothing listens there
  ModbusRemoteIo io(c);
  const auto s = io.connect();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("does not answer"), std::string::npos);
  io.disconnect();
}

}  // namespace
}  // namespace picker
