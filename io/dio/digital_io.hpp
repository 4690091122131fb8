#pragma once
// Digital I/O contract: channel-numbered 24 V lines. read/write are cheap (a cached image for
// remote couplers, refreshed by the backend) and never block the supervisor tick.
#include <cstdint>
#include <memory>

#include "core/error.hpp"
#include "core/guarded.hpp"

namespace picker {

class DigitalIo {
 public:
  virtual ~DigitalIo() = default;
  DigitalIo() = default;
  DigitalIo(const DigitalIo&) = delete;
  DigitalIo& operator=(const DigitalIo&) = delete;

  virtual Status connect() = 0;
  virtual void disconnect() = 0;
  virtual bool connected() const = 0;
  virtual bool input(int channel) const = 0;
  virtual void setOutput(int channel, bool value) = 0;
  virtual bool output(int channel) const = 0;
};

// Digital I/O whose calls never throw. A call that throws reads as the line being off: connected()
// false (the station stops for the I/O lost), an input open (E-stop open, which fails safe).
class GuardedDigitalIo final : public DigitalIo {
 public:
  explicit GuardedDigitalIo(std::unique_ptr<DigitalIo> io) : io_(std::move(io)) {}
  Status connect() override { return guard_.call("connect", [&] { return io_->connect(); }); }
  void disconnect() override { guard_.run("disconnect", [&] { io_->disconnect(); }); }
  bool connected() const override { return read("connected", [&] { return io_->connected(); }); }
  bool input(int channel) const override { return read("input", [&] { return io_->input(channel); }); }
  void setOutput(int channel, bool value) override { guard_.run("setOutput", [&] { io_->setOutput(channel, value); }); }
  bool output(int channel) const override { return read("output", [&] { return io_->output(channel); }); }

 private:
  template <class F>
  bool read(const char* what, F&& f) const {
    return guard_.call(what, std::forward<F>(f), [](const std::string&) { return false; });
  }
  std::unique_ptr<DigitalIo> io_;
  mutable ExceptionGuard guard_{"dio"};
};

}  // namespace picker
