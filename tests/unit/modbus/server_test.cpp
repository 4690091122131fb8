// The server against a real libmodbus client and against raw sockets playing hostile clients.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <functional>
#include <thread>
#include <vector>

#include "io/modbus/modbus_handle.hpp"
#include "io/modbus/server.hpp"

namespace picker::plc {
namespace {

// The reply leaves before the server thread hands the write to the image: poll briefly.
bool eventually(const std::function<bool()>& pred) {
  for (int i = 0; i < 100; ++i) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return false;
}

class ServerTest : public ::testing::Test {
 protected:
  void start(PlcConfig c = PlcConfig{}, double byte_timeout_ms = 100) {
    c.port = 0;  // ephemeral
    c.byte_timeout_ms = byte_timeout_ms;
    server_ = std::make_unique<ModbusServer>(c, image_, WriteLimits{3, 2});
    ASSERT_TRUE(server_->start());
    StatusImage s;
    for (int i = 0; i < ir::kCount; ++i) s.input[static_cast<size_t>(i)] = static_cast<uint16_t>(100 + i);
    s.discrete = 0b101;
    image_.exchange(s);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  modbus_t* client() {
    auto c = connectTcp("127.0.0.1", server_->port(), 1, std::chrono::seconds(1));
    EXPECT_TRUE(c) << c.error().message;
    if (!c) return nullptr;
    clients_.push_back(std::move(c.value()));
    return clients_.back().get();
  }
  // A raw connection from a loopback address of our choice (all of 127.0.0.0/8 is this host).
  int rawFrom(const char* source) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in s{};
    s.sin_family = AF_INET;
    ::inet_pton(AF_INET, source, &s.sin_addr);
    EXPECT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&s), sizeof s), 0) << source;
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(server_->port()));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    timeval tv{1, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    fds_.push_back(fd);
    return fd;
  }
  // Function code of the reply to one request on `fd` (0x80 set: an exception), -1 for none.
  static int ask(int fd, std::vector<uint8_t> pdu) {
    std::vector<uint8_t> f = {0, 7, 0, 0, 0, static_cast<uint8_t>(pdu.size() + 1), 1};
    f.insert(f.end(), pdu.begin(), pdu.end());
    if (::send(fd, f.data(), f.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(f.size())) return -1;
    uint8_t reply[260];
    const ssize_t n = ::recv(fd, reply, sizeof reply, 0);
    return n >= 8 ? reply[7] : -1;
  }
  static int readOne(int fd) { return ask(fd, {4, 0, 0, 0, 1}); }
  static int writeHeartbeat(int fd) {
    return ask(fd, {6, 0, static_cast<uint8_t>(hr::kPlcHeartbeat), 0, 9});
  }
  void waitOpen(int n) {
    for (int i = 0; i < 200 && server_->stats().open.load() != n; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ASSERT_EQ(server_->stats().open.load(), n);
  }
  int raw() { return rawFrom("127.0.0.1"); }
  void TearDown() override {
    clients_.clear();
    for (int fd : fds_) ::close(fd);
    if (server_) server_->stop();
  }
  PlcImage image_;
  std::unique_ptr<ModbusServer> server_;
  std::vector<ModbusConnection> clients_;
  std::vector<int> fds_;
};

TEST_F(ServerTest, ServesStatusAndTakesWrites) {
  start();
  modbus_t* c = client();
  uint16_t regs[ir::kCount];
  ASSERT_EQ(modbus_read_input_registers(c, 0, ir::kCount, regs), ir::kCount);
  EXPECT_EQ(regs[0], 100);
  EXPECT_EQ(regs[32], 132);
  uint8_t bits[di::kCount];
  ASSERT_EQ(modbus_read_input_bits(c, 0, di::kCount, bits), di::kCount);
  EXPECT_EQ(bits[0], 1);
  EXPECT_EQ(bits[1], 0);
  EXPECT_EQ(bits[2], 1);
  const uint16_t cmd[3] = {1, 7, 1};
  ASSERT_EQ(modbus_write_registers(c, 0, 3, cmd), 3);
  EXPECT_TRUE(eventually([&] { return image_.control().holding[hr::kCmdSeq] == 7; }));
  ASSERT_EQ(modbus_write_bit(c, coil::kStart, 1), 1);
  EXPECT_TRUE(eventually([&] { return (image_.control().coils & (1u << coil::kStart)) != 0; }));
}

// A defect inside the server (here its fault injection) costs the connections, not the server:
// it serves again at once, and the station hears of it through the image.
TEST_F(ServerTest, AnExceptionInsideTheServerDropsTheConnectionsReportsItAndServesAgain) {
  PlcConfig c;
  c.fault_throw_after_requests = 2;
  start(c);
  const int other = raw();
  EXPECT_EQ(readOne(other), 4);
  const int fd = raw();
  waitOpen(2);
  EXPECT_EQ(readOne(fd), -1) << "request 2 throws: no reply";
  char b;
  EXPECT_EQ(::recv(fd, &b, 1, 0), 0) << "its connection closed";
  EXPECT_EQ(::recv(other, &b, 1, 0), 0) << "and every other";
  EXPECT_TRUE(eventually([&] { return image_.control().server_faults == 1; }));
  const ControlImage after = image_.control();
  EXPECT_NE(after.last_server_fault.find("request 2 threw"), std::string::npos) << after.last_server_fault;
  EXPECT_NE(after.last_server_fault.find("dropped 2 connections"), std::string::npos) << after.last_server_fault;
  EXPECT_EQ(server_->stats().restarts.load(), 1u);
  // Serving again, for good: request 3 and on are answered.
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  const int again = raw();
  EXPECT_EQ(readOne(again), 4);
  EXPECT_EQ(readOne(again), 4);
  EXPECT_EQ(image_.control().server_faults, 1u);
}

TEST_F(ServerTest, OutOfRangeWriteGetsException3AndChangesNothing) {
  start();
  modbus_t* c = client();
  ASSERT_EQ(modbus_write_register(c, hr::kCntrlCmd, 42), -1);
  EXPECT_EQ(errno, EMBXILVAL);
  EXPECT_EQ(image_.control().holding[hr::kCntrlCmd], 0);
  ASSERT_EQ(modbus_write_register(c, hr::kPartId, 3), -1);
  EXPECT_EQ(errno, EMBXILVAL);
  uint16_t r;
  ASSERT_EQ(modbus_read_input_registers(c, ir::kCount, 1, &r), -1);  // beyond the map
}

TEST_F(ServerTest, HalfFrameDoesNotStallOthersAndIsDropped) {
  start(PlcConfig{}, 2000);
  const int slow = raw();
  const uint8_t half[] = {0, 1, 0, 0, 0, 6, 1, 4};  // 8 of 12 bytes
  ASSERT_EQ(::send(slow, half, sizeof half, 0), static_cast<ssize_t>(sizeof half));
  modbus_t* c = client();
  uint16_t r;
  // Others are served while the half frame waits for its bytes.
  for (int i = 0; i < 50; ++i) ASSERT_EQ(modbus_read_input_registers(c, 0, 1, &r), 1);
  EXPECT_EQ(server_->stats().dropped_partial.load(), 0u);
  // The half frame is dropped after the byte timeout: the peer sees EOF.
  timeval tv{5, 0};
  ::setsockopt(slow, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  char buf[16];
  EXPECT_EQ(::recv(slow, buf, sizeof buf, 0), 0);
  EXPECT_EQ(server_->stats().dropped_partial.load(), 1u);
}

TEST_F(ServerTest, BrokenFramesCloseTheConnection) {
  start();
  const int fd = raw();
  const uint8_t bad_protocol[] = {0, 1, 0, 9, 0, 6, 1, 4, 0, 0, 0, 1};
  ASSERT_EQ(::send(fd, bad_protocol, sizeof bad_protocol, 0), static_cast<ssize_t>(sizeof bad_protocol));
  char buf[16];
  EXPECT_EQ(::recv(fd, buf, sizeof buf, 0), 0);
  const int fd2 = raw();
  const uint8_t bad_length[] = {0, 1, 0, 0, 0x10, 0, 1, 4};
  ::send(fd2, bad_length, sizeof bad_length, 0);
  EXPECT_EQ(::recv(fd2, buf, sizeof buf, 0), 0);
  EXPECT_GE(server_->stats().dropped_broken.load(), 2u);
  // And the server still serves.
  uint16_t r;
  EXPECT_EQ(modbus_read_input_registers(client(), 0, 1, &r), 1);
}

TEST_F(ServerTest, UnknownFunctionGetsException1) {
  start();
  const int fd = raw();
  const uint8_t req[] = {0, 9, 0, 0, 0, 2, 1, 0x2B};
  ::send(fd, req, sizeof req, 0);
  uint8_t resp[16];
  ASSERT_EQ(::recv(fd, resp, sizeof resp, 0), 9);
  EXPECT_EQ(resp[7], 0x2B | 0x80);
  EXPECT_EQ(resp[8], 1);
  EXPECT_EQ(resp[1], 9);  // transaction id echoed
}

TEST_F(ServerTest, OtherUnitIdsAreIgnored) {
  start();
  const int fd = raw();
  const uint8_t req[] = {0, 1, 0, 0, 0, 6, 9, 4, 0, 0, 0, 1};
  ::send(fd, req, sizeof req, 0);
  uint8_t resp[16];
  EXPECT_EQ(::recv(fd, resp, sizeof resp, 0), -1);  // timeout: no reply
  EXPECT_EQ(server_->stats().ignored.load(), 1u);
}

TEST_F(ServerTest, TenClientsAtOnceBeyondTheLimitDropTheLongestIdle) {
  PlcConfig c;
  c.max_clients = 4;
  start(c);
  std::vector<modbus_t*> cs;
  for (int i = 0; i < 10; ++i) {
    cs.push_back(client());
    uint16_t r;
    EXPECT_EQ(modbus_read_input_registers(cs.back(), 0, 1, &r), 1) << i;
  }
  EXPECT_LE(server_->stats().open.load(), 4);
  // The newest four still work.
  for (int i = 6; i < 10; ++i) {
    uint16_t r;
    EXPECT_EQ(modbus_read_input_registers(cs[static_cast<size_t>(i)], 0, 1, &r), 1) << i;
  }
}

TEST_F(ServerTest, ClientVanishingMidFrameLeavesTheServerServing) {
  start();
  for (int i = 0; i < 20; ++i) {
    const int fd = raw();
    const uint8_t half[] = {0, 1, 0, 0, 0, 6, 1};
    ::send(fd, half, sizeof half, 0);
    ::close(fd);
    fds_.pop_back();
  }
  // Each was taken in and let go. Waited for, since a server starved of the processor (valgrind on
  // a loaded machine) may not have drained its accept queue before the next client's connect
  // times out.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while ((server_->stats().accepted < 20 || server_->stats().open > 0) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  EXPECT_EQ(server_->stats().accepted.load(), 20u);
  EXPECT_EQ(server_->stats().open.load(), 0);
  uint16_t r;
  EXPECT_EQ(modbus_read_input_registers(client(), 0, 1, &r), 1);
}

TEST_F(ServerTest, SingleWriterRuleRefusesOtherWriters) {
  PlcConfig c;
  c.writers = {"10.0.0.1"};  // not us
  start(c);
  modbus_t* cl = client();
  ASSERT_EQ(modbus_write_register(cl, hr::kPlcHeartbeat, 5), -1);
  EXPECT_EQ(errno, EMBXILFUN);
  uint16_t r;
  EXPECT_EQ(modbus_read_input_registers(cl, 0, 1, &r), 1);
}

// Empty plc.writers: only this machine may write; a listed network may; reads are open to all.
TEST_F(ServerTest, WritersAreLoopbackByDefaultAndMayBeNetworks) {
  PlcConfig c;
  c.writers = {"127.0.0.0/30"};
  start(c);
  const int inside = rawFrom("127.0.0.2");
  const int outside = rawFrom("127.0.0.9");
  EXPECT_EQ(writeHeartbeat(inside), 6);
  EXPECT_EQ(writeHeartbeat(outside), 0x86);
  EXPECT_EQ(readOne(outside), 4);
  EXPECT_EQ(server_->stats().refused_writes.load(), 1u);
}

TEST_F(ServerTest, AWriterIsNeverDroppedToMakeRoomForAReader) {
  PlcConfig c;
  c.max_clients = 2;
  c.writers = {"127.0.0.1"};
  start(c);
  const int plc = rawFrom("127.0.0.1");
  ASSERT_EQ(readOne(plc), 4);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // the writer is the longest idle
  const int reader1 = rawFrom("127.0.0.2");
  ASSERT_EQ(readOne(reader1), 4);
  const int reader2 = rawFrom("127.0.0.3");  // full: reader1 goes, not the idler writer
  ASSERT_EQ(readOne(reader2), 4);
  char b;
  EXPECT_EQ(::recv(reader1, &b, 1, 0), 0);
  EXPECT_EQ(writeHeartbeat(plc), 6);
  waitOpen(2);
}

TEST_F(ServerTest, AReaderIsRefusedWhenEveryConnectionIsAWriter) {
  PlcConfig c;
  c.max_clients = 1;
  c.writers = {"127.0.0.1"};
  start(c);
  const int plc = rawFrom("127.0.0.1");
  ASSERT_EQ(readOne(plc), 4);
  const int reader = rawFrom("127.0.0.2");
  char b;
  EXPECT_EQ(::recv(reader, &b, 1, 0), 0);
  EXPECT_EQ(server_->stats().refused.load(), 1u);
  EXPECT_EQ(writeHeartbeat(plc), 6);
  // A second writer's connection replaces the first (a PLC reconnecting after a cable pull).
  const int again = rawFrom("127.0.0.1");
  EXPECT_EQ(writeHeartbeat(again), 6);
  EXPECT_EQ(::recv(plc, &b, 1, 0), 0);
}

TEST_F(ServerTest, AllowListRefusesConnections) {
  PlcConfig c;
  c.allow_clients = {"10.0.0.1"};
  start(c);
  const int fd = raw();
  char buf[4];
  EXPECT_EQ(::recv(fd, buf, sizeof buf, 0), 0);
  EXPECT_EQ(server_->stats().refused.load(), 1u);
}

TEST_F(ServerTest, CoilsClearedByTheSupervisorReadBackAsZero) {
  start();
  modbus_t* c = client();
  ASSERT_EQ(modbus_write_bit(c, coil::kReset, 1), 1);
  StatusImage s;
  s.coils_handled = 1u << coil::kReset;
  image_.exchange(s);
  std::this_thread::sleep_for(std::chrono::milliseconds(60));
  uint8_t bit = 1;
  ASSERT_EQ(modbus_read_bits(c, coil::kReset, 1, &bit), 1);
  EXPECT_EQ(bit, 0);
}

}  // namespace
}  // namespace picker::plc
