#pragma once
// Digital I/O contract: channel-numbered 24 V lines. read/write are cheap (a cached image for
// remote couplers, refreshed by the backend) and never block the supervisor tick.
#include <cstdint>

#include "core/error.hpp"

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

}  // namespace picker
