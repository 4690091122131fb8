#pragma once
// IPv4 addresses and networks as plc.allow_clients and plc.writers name them: "192.168.10.20",
// "192.168.10.0/24", or "any" for every address.
#include <arpa/inet.h>

#include <cstdint>
#include <optional>
#include <string>

namespace picker {

struct Ipv4Net {
  uint32_t network = 0;  // host byte order, host bits cleared
  uint32_t mask = 0;
  bool contains(uint32_t address) const { return (address & mask) == network; }
};

// Host bits in a network ("10.0.0.5/24") are cleared, as 10.0.0.0/24.
inline std::optional<Ipv4Net> parseIpv4Net(const std::string& text) {
  if (text == "any") return Ipv4Net{};
  const auto slash = text.find('/');
  int prefix = 32;
  if (slash != std::string::npos) {
    const std::string p = text.substr(slash + 1);
    if (p.empty() || p.size() > 2 || p.find_first_not_of("0123456789") != std::string::npos) return std::nullopt;
    prefix = std::stoi(p);
    if (prefix > 32) return std::nullopt;
  }
  in_addr a{};
  if (::inet_pton(AF_INET, text.substr(0, slash).c_str(), &a) != 1) return std::nullopt;
  Ipv4Net n;
  n.mask = prefix == 0 ? 0u : ~0u << (32 - prefix);
  n.network = ntohl(a.s_addr) & n.mask;
  return n;
}

}  // namespace picker
