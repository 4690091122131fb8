// The Modbus TCP belt backend against a libmodbus server playing the drive: the run coil and the
// set speed it writes, the travel from the encoder's count (across the counter's wrap), the drive's
// fault input, the drive going away and coming back, and the belt stopped when it disconnects.
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <sys/select.h>
#include <unistd.h>

#include <atomic>
#include <functional>
#include <thread>

#include "io/belt/modbus_belt.hpp"
#include "io/modbus/word_codec.hpp"

namespace picker {
namespace {

// A drive: coils, discrete inputs, holding and input registers (16 of each), served by
// libmodbus's own receive/reply loop. The test sets the encoder count and the fault input.
class Drive {
 public:
  explicit Drive(int port) : port_(port) { start(); }
  ~Drive() { stop(); }
  void start() {
    quit_ = false;
    ctx_ = modbus_new_tcp("127.0.0.1", port_);
    map_ = modbus_mapping_new(16, 16, 16, 16);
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
            plc::encodeU32(count, WordOrder::kCdab, &map_->tab_input_registers[4]);  // at 4 and 5, low word first
            map_->tab_input_bits[7] = fault;
            modbus_reply(ctx_, q, n, map_);
            run_coil = map_->tab_bits[2];
            speed_register = map_->tab_registers[3];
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
  std::atomic<uint32_t> count{0};
  std::atomic<uint8_t> fault{0}, run_coil{0};
  std::atomic<uint16_t> speed_register{0};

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

ModbusBeltConfig driveConfig(int port) {
  ModbusBeltConfig c;
  c.port = port;
  c.poll_ms = 5;
  c.run_coil = 2;
  c.speed_register = 3;
  c.speed_units_per_mm_s = 10;
  c.encoder_register = 4;
  c.encoder_word_order = WordOrder::kCdab;
  c.counts_per_mm = 20;
  c.fault_input = 7;
  return c;
}

TEST(ModbusBelt, RunsTheDriveAndCountsTheTravelAcrossTheCountersWrap) {
  const int port = 22000 + getpid() % 1000;
  Drive drive(port);
  drive.count = 0xFFFFF000u;  // 4096 counts before the wrap
  ModbusBelt belt(driveConfig(port));
  EXPECT_FALSE(belt.run(100).ok());  // not connected
  ASSERT_TRUE(belt.connect());
  ASSERT_TRUE(belt.run(123.4).ok());
  EXPECT_TRUE(eventually([&] { return drive.run_coil == 1 && drive.speed_register == 1234; }));
  EXPECT_TRUE(belt.status().running);
  // 8192 counts on, across the wrap: 409.6 mm at 20 counts/mm.
  drive.count = 0x00001000u;
  EXPECT_TRUE(eventually([&] { return std::abs(belt.status().travel_mm - 409.6) < 1e-6; }));
  EXPECT_GT(belt.status().speed_mm_s, 0);
  EXPECT_TRUE(belt.status().fault.empty());
  drive.fault = 1;
  EXPECT_TRUE(eventually([&] { return !belt.status().fault.empty(); }));
  EXPECT_NE(belt.status().fault.find("discrete input 7"), std::string::npos) << belt.status().fault;
  drive.fault = 0;
  ASSERT_TRUE(belt.run(0).ok());
  EXPECT_TRUE(eventually([&] { return drive.run_coil == 0 && drive.speed_register == 0; }));
  EXPECT_FALSE(belt.status().running);
  belt.disconnect();
}

TEST(ModbusBelt, ADriveThatGoesAwayIsReportedAndReconnected) {
  const int port = 23000 + getpid() % 1000;
  Drive drive(port);
  ModbusBelt belt(driveConfig(port));
  ASSERT_TRUE(belt.connect());
  ASSERT_TRUE(belt.run(50).ok());
  EXPECT_TRUE(eventually([&] { return drive.run_coil == 1; }));
  drive.stop();
  EXPECT_TRUE(eventually([&] { return !belt.status().connected; }, 1000));
  EXPECT_FALSE(belt.status().running);
  drive.start();
  EXPECT_TRUE(eventually([&] { return belt.status().connected; }, 3000));
  // Found again, the drive stays stopped until it is told to run.
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(drive.run_coil, 0);
  EXPECT_FALSE(belt.status().running);
  ASSERT_TRUE(belt.run(50).ok());
  EXPECT_TRUE(eventually([&] { return drive.run_coil == 1; }));
  // Disconnecting stops the belt before the link closes.
  belt.disconnect();
  EXPECT_TRUE(eventually([&] { return drive.run_coil == 0; }, 500));
}

TEST(ModbusBelt, ConnectFailsWhenNothingAnswers) {
  ModbusBeltConfig c;
  c.port = 1;  // nothing listens there
  ModbusBelt belt(c);
  const auto s = belt.connect();
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("does not answer"), std::string::npos);
  belt.disconnect();
}

}  // namespace
}  // namespace picker
