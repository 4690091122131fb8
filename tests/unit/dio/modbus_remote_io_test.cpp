// The remote I/O backend against a libmodbus server playing the coupler, including the coupler
// going away and coming back.
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <sys/select.h>
#include <unistd.h>

#include <atomic>
#include <thread>

#include "io/dio/modbus_remote_io.hpp"
#include "unit/modbus/modbus_device_double.hpp"

namespace picker {
namespace {

// A coupler: 16 discrete inputs and 16 coils.
struct Coupler {
  explicit Coupler(int port)
      : device(port, [this](modbus_mapping_t* m) { for (int i = 0; i < 16; ++i) m->tab_input_bits[i] = inputs_[i]; },
               [this](modbus_mapping_t* m) { for (int i = 0; i < 16; ++i) coils_[i] = m->tab_bits[i]; }) {}
  void start() { device.start(); }
  void stop() { device.stop(); }
  std::atomic<uint8_t> inputs_[16] = {};
  std::atomic<uint8_t> coils_[16] = {};
  test::ModbusDeviceDouble device;  // last: its thread reads the members above
};

using test::eventually;

TEST(ModbusRemoteIo, MirrorsTheCouplerAndSurvivesItGoingAway) {
  const int port = 21000 + getpid() % 1000;
  Coupler coupler(port);
  DioConfig c;
  c.backend = DioBackend::kModbusRemoteIo;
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
