#pragma once
// libmodbus's context and mapping as owned handles, so that one place frees them on every path:
// the PLC server, the remote I/O and belt clients, the CLI and the tests all use these.
#include <modbus/modbus.h>

#include <cerrno>
#include <chrono>
#include <memory>
#include <string>

#include "core/error.hpp"

namespace picker::plc {

// A context whose sockets belong to its owner (a server's listening and client sockets): freed,
// never closed here.
struct ContextFree {
  void operator()(modbus_t* c) const { modbus_free(c); }
};
using ModbusContext = std::unique_ptr<modbus_t, ContextFree>;

// A client's context: its one socket is closed with it (a no-op when it never connected).
struct ConnectionClose {
  void operator()(modbus_t* c) const {
    modbus_close(c);
    modbus_free(c);
  }
};
using ModbusConnection = std::unique_ptr<modbus_t, ConnectionClose>;

struct MappingFree {
  void operator()(modbus_mapping_t* m) const { modbus_mapping_free(m); }
};
using ModbusMapping = std::unique_ptr<modbus_mapping_t, MappingFree>;

// A Modbus TCP client of `host`:`port` for unit `unit`, connected, waiting up to
// `response_timeout` for each reply; or why not.
inline Expected<ModbusConnection> connectTcp(const std::string& host, int port, int unit,
                                             std::chrono::microseconds response_timeout) {
  const std::string where = host + ":" + std::to_string(port);
  ModbusConnection c(modbus_new_tcp(host.c_str(), port));
  if (!c) return Error{"Modbus TCP client for " + where + ": " + modbus_strerror(errno)};
  modbus_set_slave(c.get(), unit);
  const auto us = response_timeout.count() < 0 ? 0 : response_timeout.count();
  modbus_set_response_timeout(c.get(), static_cast<uint32_t>(us / 1000000), static_cast<uint32_t>(us % 1000000));
  if (modbus_connect(c.get()) != 0) return Error{"cannot connect to " + where + ": " + modbus_strerror(errno)};
  return c;
}

}  // namespace picker::plc
