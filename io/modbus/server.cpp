#include "io/modbus/server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <optional>
#include <vector>
#include <stdexcept>
#include <thread>

#include "core/guarded.hpp"
#include "core/ipv4_net.hpp"
#include "core/log.hpp"
#include "io/modbus/modbus_handle.hpp"

namespace picker::plc {
namespace {
using SteadyClock = std::chrono::steady_clock;
const char* kLog = "plc";

std::vector<Ipv4Net> nets(const std::vector<std::string>& texts) {
  std::vector<Ipv4Net> out;
  for (const auto& t : texts)
    if (auto n = parseIpv4Net(t)) out.push_back(*n);  // the config loader has refused the rest
  return out;
}

bool listed(const std::vector<Ipv4Net>& list, uint32_t peer) {
  return std::any_of(list.begin(), list.end(), [&](const Ipv4Net& n) { return n.contains(peer); });
}
}  // namespace

struct ModbusServer::Connection {
  int fd = -1;
  std::string peer;
  bool may_write = true;
  bool write_refusal_logged = false;
  std::vector<uint8_t> buffer;
  SteadyClock::time_point last_activity;
  SteadyClock::time_point partial_since;
  bool partial = false;
};

struct ModbusServer::Impl {
  struct {
    ModbusContext ctx;
    ModbusMapping map;
  } modbus;
  int listen_fd = -1;
  std::vector<Connection> connections;
  ~Impl() {
    for (auto& c : connections) ::close(c.fd);
    if (listen_fd >= 0) ::close(listen_fd);
  }
};

ModbusServer::ModbusServer(const PlcConfig& config, PlcImage& image, WriteLimits limits)
    : config_(config), image_(image), impl_(std::make_unique<Impl>()) {
  validator_.unit_id = config.unit_id;
  validator_.limits = limits;
  allowed_ = nets(config.allow_clients);
  writers_ = config.writers.empty() ? std::vector<Ipv4Net>{*parseIpv4Net("127.0.0.0/8")} : nets(config.writers);
}

ModbusServer::~ModbusServer() { stop(); }

Status ModbusServer::start() {
  auto& m = impl_->modbus;
  m.ctx.reset(modbus_new_tcp(config_.bind_address.c_str(), config_.port));
  if (!m.ctx) return Error{std::string("modbus_new_tcp: ") + modbus_strerror(errno)};
  modbus_set_slave(m.ctx.get(), config_.unit_id);
  m.map.reset(modbus_mapping_new(coil::kCount, di::kCount, hr::kCount, ir::kCount));
  if (!m.map) return Error{std::string("modbus_mapping_new: ") + modbus_strerror(errno)};
  const ControlImage c = image_.control();
  std::copy(c.holding.begin(), c.holding.end(), m.map->tab_registers);
  impl_->listen_fd = modbus_tcp_listen(m.ctx.get(), 16);
  if (impl_->listen_fd < 0) {
    const int err = errno;
    return Error{"cannot listen on " + config_.bind_address + ":" + std::to_string(config_.port) + ": " +
                 modbus_strerror(err)};
  }
  ::fcntl(impl_->listen_fd, F_SETFL, ::fcntl(impl_->listen_fd, F_GETFL) | O_NONBLOCK);
  sockaddr_in addr{};
  socklen_t len = sizeof addr;
  ::getsockname(impl_->listen_fd, reinterpret_cast<sockaddr*>(&addr), &len);
  port_ = ntohs(addr.sin_port);
  log::info(kLog, "Modbus TCP listening on " + config_.bind_address + ":" + std::to_string(port_) + ", unit " +
                      std::to_string(config_.unit_id));
  thread_ = std::thread([this] { run(); });
  return success();
}

void ModbusServer::stop() {
  quit_ = true;
  if (thread_.joinable()) thread_.join();
}

// The serving loop again after an exception, with every connection closed: the PLC reconnects.
// The station hears of it through the image: a request may have been lost with the connection.
void ModbusServer::run() {
  while (!quit_) {
    std::string what;
    if (runGuarded(kLog, "PLC server", [this] { serve(); }, &what)) break;
    ++stats_.restarts;
    const size_t dropped = impl_->connections.size();
    for (auto& c : impl_->connections) ::close(c.fd);
    impl_->connections.clear();
    stats_.open = 0;
    image_.reportServerFault("the Modbus server threw (" + what + "); it restarted and dropped " +
                             std::to_string(dropped) + " connection" + (dropped == 1 ? "" : "s"));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

void ModbusServer::serve() {
  auto& conns = impl_->connections;
  std::vector<pollfd> fds;
  std::vector<std::pair<size_t, Drop>> to_drop;
  while (!quit_) {
    publishStatus();
    fds.clear();
    fds.push_back({impl_->listen_fd, POLLIN, 0});
    for (const auto& c : conns) fds.push_back({c.fd, POLLIN, 0});
    const int ready = ::poll(fds.data(), fds.size(), 20);
    if (ready < 0 && errno != EINTR) throw std::runtime_error(std::string("poll: ") + std::strerror(errno));
    const auto now = SteadyClock::now();
    // Read every connection first (indices stay valid), then drop from the back.
    to_drop.clear();
    for (size_t i = 0; i < conns.size(); ++i)
      if (fds[i + 1].revents & (POLLIN | POLLHUP | POLLERR))
        if (auto d = readAndAnswer(conns[i], now)) to_drop.emplace_back(i, std::move(*d));
    for (auto it = to_drop.rbegin(); it != to_drop.rend(); ++it) dropConnection(it->first, *it->second.counter, it->second.why);
    expireConnections(now);
    if (fds[0].revents & POLLIN) acceptConnections(now);
  }
}

// Status in: the supervisor's latest image, and the coils it has handled cleared.
void ModbusServer::publishStatus() {
  auto& m = impl_->modbus;
  const StatusImage s = image_.takeStatus();
  std::copy(s.input.begin(), s.input.end(), m.map->tab_input_registers);
  for (int i = 0; i < di::kCount; ++i) m.map->tab_input_bits[i] = (s.discrete >> i) & 1;
  for (int i = 0; i < coil::kCount; ++i)
    if ((s.coils_handled >> i) & 1) m.map->tab_bits[i] = 0;
}

// What the connection sent, and an answer to every whole request in it, in order.
std::optional<ModbusServer::Drop> ModbusServer::readAndAnswer(Connection& c, Instant now) {
  uint8_t tmp[1024];
  const ssize_t n = ::recv(c.fd, tmp, sizeof tmp, MSG_DONTWAIT);
  if (n <= 0) {
    if (n < 0 && (errno == EAGAIN || errno == EINTR)) return std::nullopt;
    return Drop{&stats_.closed, "closed by peer"};
  }
  c.buffer.insert(c.buffer.end(), tmp, tmp + n);
  c.last_activity = now;
  while (true) {
    const FrameCheck fc = checkFrame(c.buffer.data(), c.buffer.size());
    if (fc.status == FrameStatus::kBroken) return Drop{&stats_.dropped_broken, "broken frame: " + fc.why};
    if (fc.status == FrameStatus::kIncomplete) {
      if (!c.buffer.empty() && !c.partial) {
        c.partial = true;
        c.partial_since = now;
      }
      if (c.buffer.empty()) c.partial = false;
      return std::nullopt;
    }
    c.partial = false;
    answer(c, c.buffer.data(), fc.length);
    c.buffer.erase(c.buffer.begin(), c.buffer.begin() + static_cast<std::ptrdiff_t>(fc.length));
  }
}

// One whole request: checked, then answered by libmodbus or with an exception, or ignored; what it
// wrote goes into the image.
void ModbusServer::answer(Connection& c, const uint8_t* frame, size_t length) {
  auto& m = impl_->modbus;
  const RequestCheck rc = checkRequest(frame, length, validator_, c.may_write);
  if (++stats_.requests == static_cast<uint64_t>(config_.fault_throw_after_requests))
    throw std::runtime_error("request " + std::to_string(stats_.requests) +
                             " threw (fault injection plc.fault.throw_after_requests)");
  modbus_set_socket(m.ctx.get(), c.fd);
  if (rc.verdict == Verdict::kIgnore) {
    ++stats_.ignored;
    return;
  }
  if (rc.verdict == Verdict::kException) {
    ++stats_.exceptions;
    if (rc.writes && !c.may_write) {
      ++stats_.refused_writes;
      if (!c.write_refusal_logged)
        log::warn(kLog, "write refused from " + c.peer + ": not in plc.writers" +
                            (config_.writers.empty() ? " (empty: this machine only)" : ""));
      c.write_refusal_logged = true;
    }
    modbus_reply_exception(m.ctx.get(), frame, rc.exception);
    return;
  }
  modbus_reply(m.ctx.get(), frame, static_cast<int>(length), m.map.get());
  // Only the range written travels: the supervisor may have cleared other coils since.
  for (int a = rc.write_address; rc.writes && a < rc.write_address + rc.write_count; ++a) {
    if (rc.writes_coils)
      image_.setCoil(a, m.map->tab_bits[a] != 0);
    else
      image_.setHolding(a, m.map->tab_registers[a]);
  }
}

// Timeouts: a half-sent frame, or silence.
void ModbusServer::expireConnections(Instant now) {
  const auto byte_timeout = std::chrono::duration<double, std::milli>(config_.byte_timeout_ms);
  const auto idle_timeout = std::chrono::duration<double, std::milli>(config_.idle_timeout_ms);
  auto& conns = impl_->connections;
  for (size_t i = conns.size(); i-- > 0;) {
    if (conns[i].partial && now - conns[i].partial_since > byte_timeout)
      dropConnection(i, stats_.dropped_partial, "frame incomplete after byte timeout");
    else if (now - conns[i].last_activity > idle_timeout)
      dropConnection(i, stats_.dropped_idle, "idle");
  }
}

void ModbusServer::acceptConnections(Instant now) {
  auto& conns = impl_->connections;
  while (true) {
    sockaddr_in peer{};
    socklen_t len = sizeof peer;
    const int fd = ::accept(impl_->listen_fd, reinterpret_cast<sockaddr*>(&peer), &len);
    if (fd < 0) return;
    char ip[INET_ADDRSTRLEN] = {0};
    ::inet_ntop(AF_INET, &peer.sin_addr, ip, sizeof ip);
    const std::string who = ip;
    const uint32_t peer_address = ntohl(peer.sin_addr.s_addr);
    const auto refuse = [&](const std::string& why) {
      log::warn(kLog, "refused connection from " + who + ": " + why);
      ++stats_.refused;  // before the close: a peer that sees EOF may read the count at once
      ::close(fd);
    };
    if (!allowed_.empty() && !listed(allowed_, peer_address)) {
      refuse("not in plc.allow_clients");
      continue;
    }
    const bool writer = listed(writers_, peer_address);
    if (static_cast<int>(conns.size()) >= config_.max_clients) {
      // Make room: the longest-idle reader goes. A writer is never dropped for a reader, so a
      // poller storm cannot lock the PLC out; a writer may replace the longest-idle writer
      // (most often its own connection, half-open after a cable pull).
      std::optional<size_t> oldest;
      for (int pass = 0; pass < (writer ? 2 : 1) && !oldest; ++pass)
        for (size_t i = 0; i < conns.size(); ++i)
          if (conns[i].may_write == (pass == 1) && (!oldest || conns[i].last_activity < conns[*oldest].last_activity))
            oldest = i;
      if (!oldest) {
        refuse("client limit reached (plc.max_clients " + std::to_string(config_.max_clients) +
               "), every connection is a writer's");
        continue;
      }
      dropConnection(*oldest, stats_.dropped_idle, "client limit reached, longest idle");
    }
    const int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    Connection c;
    c.fd = fd;
    c.peer = who;
    c.may_write = writer;
    c.last_activity = now;
    conns.push_back(std::move(c));
    ++stats_.accepted;
    stats_.open = static_cast<int>(conns.size());
  }
}

void ModbusServer::dropConnection(size_t index, std::atomic<uint64_t>& counter, const std::string& why) {
  auto& conns = impl_->connections;
  log::debug(kLog, "dropping " + conns[index].peer + ": " + why);
  ++counter;  // before the close: a peer that sees EOF also sees the count
  ::close(conns[index].fd);
  conns.erase(conns.begin() + static_cast<std::ptrdiff_t>(index));
  stats_.open = static_cast<int>(conns.size());
}

}  // namespace picker::plc
