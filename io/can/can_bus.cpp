#include "io/can/can_bus.hpp"

#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

namespace picker {
namespace {

std::string errnoText() { return std::strerror(errno); }

// One file descriptor carrying whole struct can_frame records (a CAN_RAW socket, or one end of
// an AF_UNIX SOCK_SEQPACKET pair).
class FdCanBus final : public CanBus {
 public:
  FdCanBus(int fd, std::string name) : fd_(fd), name_(std::move(name)) {}
  ~FdCanBus() override { ::close(fd_); }

  Status send(const CanFrame& frame) override {
    const ssize_t n = ::send(fd_, &frame, sizeof frame, MSG_NOSIGNAL);
    if (n != static_cast<ssize_t>(sizeof frame))
      return Error{name_ + ": send failed: " + (n < 0 ? errnoText() : "short write")};
    return success();
  }

  Expected<std::optional<CanFrame>> receive(double timeout_ms) override {
    pollfd p{fd_, POLLIN, 0};
    const int rc = ::poll(&p, 1, static_cast<int>(std::ceil(timeout_ms)));
    if (rc < 0) {
      if (errno == EINTR) return std::optional<CanFrame>{};
      return Error{name_ + ": poll failed: " + errnoText()};
    }
    if (rc == 0) return std::optional<CanFrame>{};
    CanFrame f{};
    const ssize_t n = ::recv(fd_, &f, sizeof f, 0);
    if (n == 0) return Error{name_ + ": the other end closed"};
    if (n < 0) return Error{name_ + ": receive failed: " + errnoText()};
    if (n != static_cast<ssize_t>(sizeof f)) return Error{name_ + ": truncated frame (" + std::to_string(n) + " bytes)"};
    return std::optional<CanFrame>{f};
  }

  std::string name() const override { return name_; }

 private:
  int fd_;
  std::string name_;
};

}  // namespace

CanFrame makeCanFrame(uint32_t id, std::initializer_list<uint8_t> data) {
  CanFrame f{};
  f.can_id = id;
  f.can_dlc = static_cast<uint8_t>(std::min<size_t>(data.size(), CAN_MAX_DLEN));
  std::copy_n(data.begin(), f.can_dlc, f.data);
  return f;
}

Status socketCanAvailable() {
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) return Error{"socket(PF_CAN, SOCK_RAW, CAN_RAW): " + errnoText()};
  ::close(fd);
  return success();
}

Expected<std::unique_ptr<CanBus>> openSocketCan(const std::string& interface) {
  const std::string name = "SocketCAN " + interface;
  if (interface.empty() || interface.size() >= IFNAMSIZ) return Error{name + ": not a valid interface name"};
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (fd < 0) return Error{name + ": socket(PF_CAN, SOCK_RAW, CAN_RAW): " + errnoText()};
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, interface.c_str(), IFNAMSIZ - 1);
  if (::ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
    const std::string e = errnoText();
    ::close(fd);
    return Error{name + ": no such interface (" + e + ")"};
  }
  const can_err_mask_t errors = CAN_ERR_BUSOFF | CAN_ERR_CRTL | CAN_ERR_RESTARTED | CAN_ERR_ACK;
  ::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &errors, sizeof errors);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
    const std::string e = errnoText();
    ::close(fd);
    return Error{name + ": bind failed: " + e};
  }
  return std::unique_ptr<CanBus>(std::make_unique<FdCanBus>(fd, name));
}

Expected<std::pair<std::unique_ptr<CanBus>, std::unique_ptr<CanBus>>> makeCanPipe(const std::string& name) {
  int fds[2];
  if (::socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, fds) < 0)
    return Error{name + ": socketpair failed: " + errnoText()};
  return std::make_pair(std::unique_ptr<CanBus>(std::make_unique<FdCanBus>(fds[0], name + " (station end)")),
                        std::unique_ptr<CanBus>(std::make_unique<FdCanBus>(fds[1], name + " (device end)")));
}

}  // namespace picker
