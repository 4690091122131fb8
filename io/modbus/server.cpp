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
#include <vector>

#include "core/log.hpp"

namespace picker::plc {
namespace {
using SteadyClock = std::chrono::steady_clock;
const char* kLog = "plc";

struct Connection {
  int fd = -1;
  std::string peer;
  bool may_write = true;
  std::vector<uint8_t> buffer;
  SteadyClock::time_point last_activity;
  SteadyClock::time_point partial_since;
  bool partial = false;
};

// RAII over libmodbus's context and mapping.
struct ModbusContext {
  modbus_t* ctx = nullptr;
  modbus_mapping_t* map = nullptr;
  ~ModbusContext() {
    if (map) modbus_mapping_free(map);
    if (ctx) modbus_free(ctx);
  }
};

bool listed(const std::vector<std::string>& list, const std::string& peer) {
  return std::find(list.begin(), list.end(), peer) != list.end();
}
}  // namespace

struct ModbusServer::Impl {
  ModbusContext modbus;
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
}

ModbusServer::~ModbusServer() { stop(); }

Status ModbusServer::start() {
  auto& m = impl_->modbus;
  m.ctx = modbus_new_tcp(config_.bind_address.c_str(), config_.port);
  if (!m.ctx) return Error{std::string("modbus_new_tcp: ") + modbus_strerror(errno)};
  modbus_set_slave(m.ctx, config_.unit_id);
  m.map = modbus_mapping_new(coil::kCount, di::kCount, hr::kCount, ir::kCount);
  if (!m.map) return Error{std::string("modbus_mapping_new: ") + modbus_strerror(errno)};
  const ControlImage c = image_.control();
  std::copy(c.holding.begin(), c.holding.end(), m.map->tab_registers);
  impl_->listen_fd = modbus_tcp_listen(m.ctx, 16);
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

void ModbusServer::run() {
  auto& m = impl_->modbus;
  auto& conns = impl_->connections;
  const auto byte_timeout = std::chrono::duration<double, std::milli>(config_.byte_timeout_ms);
  const auto idle_timeout = std::chrono::duration<double, std::milli>(config_.idle_timeout_ms);
  std::vector<pollfd> fds;

  const auto drop = [&](size_t i, std::atomic<uint64_t>& counter, const std::string& why) {
    log::debug(kLog, "dropping " + conns[i].peer + ": " + why);
    ++counter;  // before the close: a peer that sees EOF also sees the count
    ::close(conns[i].fd);
    conns.erase(conns.begin() + static_cast<std::ptrdiff_t>(i));
    stats_.open = static_cast<int>(conns.size());
  };

  while (!quit_) {
    // Status in: the supervisor's latest image, and coils it has handled.
    const StatusImage s = image_.takeStatus();
    std::copy(s.input.begin(), s.input.end(), m.map->tab_input_registers);
    for (int i = 0; i < di::kCount; ++i) m.map->tab_input_bits[i] = (s.discrete >> i) & 1;
    for (int i = 0; i < coil::kCount; ++i)
      if ((s.coils_handled >> i) & 1) m.map->tab_bits[i] = 0;

    fds.clear();
    fds.push_back({impl_->listen_fd, POLLIN, 0});
    for (const auto& c : conns) fds.push_back({c.fd, POLLIN, 0});
    const int ready = ::poll(fds.data(), fds.size(), 20);
    if (ready < 0 && errno != EINTR) {
      log::error(kLog, std::string("poll: ") + std::strerror(errno));
      break;
    }
    const auto now = SteadyClock::now();

    // Read every connection first (indices stay valid), then handle drops.
    struct Drop {
      size_t index;
      std::atomic<uint64_t>* counter;
      std::string why;
    };
    std::vector<Drop> to_drop;
    for (size_t i = 0; i < conns.size(); ++i) {
      const short re = fds[i + 1].revents;
      if (!(re & (POLLIN | POLLHUP | POLLERR))) continue;
      Connection& c = conns[i];
      uint8_t tmp[1024];
      const ssize_t n = ::recv(c.fd, tmp, sizeof tmp, MSG_DONTWAIT);
      if (n <= 0) {
        if (n < 0 && (errno == EAGAIN || errno == EINTR)) continue;
        to_drop.push_back({i, &stats_.closed, "closed by peer"});
        continue;
      }
      c.buffer.insert(c.buffer.end(), tmp, tmp + n);
      c.last_activity = now;
      // Every whole frame in the buffer, in order.
      while (true) {
        const FrameCheck fc = checkFrame(c.buffer.data(), c.buffer.size());
        if (fc.status == FrameStatus::kBroken) {
          to_drop.push_back({i, &stats_.dropped_broken, "broken frame: " + fc.why});
          break;
        }
        if (fc.status == FrameStatus::kIncomplete) {
          if (!c.buffer.empty() && !c.partial) {
            c.partial = true;
            c.partial_since = now;
          }
          if (c.buffer.empty()) c.partial = false;
          break;
        }
        c.partial = false;
        const uint8_t* frame = c.buffer.data();
        const RequestCheck rc = checkRequest(frame, fc.length, validator_, c.may_write);
        ++stats_.requests;
        modbus_set_socket(m.ctx, c.fd);
        if (rc.verdict == Verdict::kIgnore) {
          ++stats_.ignored;
        } else if (rc.verdict == Verdict::kException) {
          ++stats_.exceptions;
          modbus_reply_exception(m.ctx, frame, rc.exception);
        } else {
          modbus_reply(m.ctx, frame, static_cast<int>(fc.length), m.map);
          if (rc.writes) {
            // Only the range written travels: the supervisor may have cleared other coils since.
            const uint8_t f = frame[7];
            const auto be16 = [&](size_t at) { return static_cast<int>((frame[at] << 8) | frame[at + 1]); };
            const int first = f == 23 ? be16(12) : be16(8);
            const int count = (f == 5 || f == 6) ? 1 : f == 23 ? be16(14) : be16(10);
            for (int a = first; a < first + count; ++a) {
              if (f == 5 || f == 15)
                image_.setCoil(a, m.map->tab_bits[a] != 0);
              else
                image_.setHolding(a, m.map->tab_registers[a]);
            }
          }
        }
        c.buffer.erase(c.buffer.begin(), c.buffer.begin() + static_cast<std::ptrdiff_t>(fc.length));
      }
    }
    // Each connection is read once per pass, so indices are unique; erase from the back.
    for (auto it = to_drop.rbegin(); it != to_drop.rend(); ++it) drop(it->index, *it->counter, it->why);

    // Timeouts: a half-sent frame, or silence.
    for (size_t i = conns.size(); i-- > 0;) {
      if (conns[i].partial && now - conns[i].partial_since > byte_timeout)
        drop(i, stats_.dropped_partial, "frame incomplete after byte timeout");
      else if (now - conns[i].last_activity > idle_timeout)
        drop(i, stats_.dropped_idle, "idle");
    }

    // New connections.
    if (fds[0].revents & POLLIN) {
      while (true) {
        sockaddr_in peer{};
        socklen_t len = sizeof peer;
        const int fd = ::accept(impl_->listen_fd, reinterpret_cast<sockaddr*>(&peer), &len);
        if (fd < 0) break;
        char ip[INET_ADDRSTRLEN] = {0};
        ::inet_ntop(AF_INET, &peer.sin_addr, ip, sizeof ip);
        const std::string who = ip;
        if (!config_.allow_clients.empty() && !listed(config_.allow_clients, who)) {
          log::warn(kLog, "refused connection from " + who + ": not in plc.allow_clients");
          ++stats_.refused;  // before the close: a peer that sees EOF may read the count at once
          ::close(fd);
          continue;
        }
        if (static_cast<int>(conns.size()) >= config_.max_clients) {
          // Make room: the longest-idle connection goes.
          size_t oldest = 0;
          for (size_t i = 1; i < conns.size(); ++i)
            if (conns[i].last_activity < conns[oldest].last_activity) oldest = i;
          drop(oldest, stats_.dropped_idle, "client limit reached, longest idle");
        }
        const int one = 1;
        ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
        Connection c;
        c.fd = fd;
        c.peer = who;
        c.may_write = config_.writers.empty() || listed(config_.writers, who);
        c.last_activity = now;
        conns.push_back(std::move(c));
        ++stats_.accepted;
        stats_.open = static_cast<int>(conns.size());
      }
    }
  }
}

}  // namespace picker::plc
