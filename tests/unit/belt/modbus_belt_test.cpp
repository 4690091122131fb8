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
#include "unit/modbus/modbus_device_double.hpp"

namespace picker {
namespace {

// A drive: the encoder's count at input registers 4 and 5 (low word first), its fault at discrete
// input 7, the run coil 2 and the speed register 3 as written.
struct Drive {
  explicit Drive(int port)
      : device(port,
               [this](modbus_mapping_t* m) {
                 plc::encodeU32(count, WordOrder::kCdab, &m->tab_input_registers[4]);
                 m->tab_input_bits[7] = fault;
               },
               [this](modbus_mapping_t* m) {
                 run_coil = m->tab_bits[2];
                 speed_register = m->tab_registers[3];
               }) {}
  void start() { device.start(); }
  void stop() { device.stop(); }
  std::atomic<uint32_t> count{0};
  std::atomic<uint8_t> fault{0}, run_coil{0};
  std::atomic<uint16_t> speed_register{0};
  test::ModbusDeviceDouble device;  // last: its thread reads the members above
};

using test::eventually;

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
  EXPECT_FALSE(belt.run(-10).ok());  // forward only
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
