// plc.allow_clients and plc.writers entries: addresses, networks and "any".
#include <gtest/gtest.h>

#include "core/ipv4_net.hpp"

namespace picker {
namespace {

uint32_t ip(const char* t) {
  in_addr a{};
  EXPECT_EQ(::inet_pton(AF_INET, t, &a), 1) << t;
  return ntohl(a.s_addr);
}

TEST(Ipv4Net, AnAddressIsItselfOnly) {
  const auto n = parseIpv4Net("192.168.10.20");
  ASSERT_TRUE(n);
  EXPECT_TRUE(n->contains(ip("192.168.10.20")));
  EXPECT_FALSE(n->contains(ip("192.168.10.21")));
}

TEST(Ipv4Net, ANetworkHoldsItsRangeWithHostBitsCleared) {
  const auto n = parseIpv4Net("192.168.10.77/24");
  ASSERT_TRUE(n);
  EXPECT_TRUE(n->contains(ip("192.168.10.0")));
  EXPECT_TRUE(n->contains(ip("192.168.10.255")));
  EXPECT_FALSE(n->contains(ip("192.168.11.1")));
  const auto loopback = parseIpv4Net("127.0.0.0/8");
  ASSERT_TRUE(loopback);
  EXPECT_TRUE(loopback->contains(ip("127.1.2.3")));
  EXPECT_FALSE(loopback->contains(ip("128.0.0.1")));
}

TEST(Ipv4Net, AnyAndSlashZeroHoldEverything) {
  for (const char* t : {"any", "0.0.0.0/0"}) {
    const auto n = parseIpv4Net(t);
    ASSERT_TRUE(n) << t;
    EXPECT_TRUE(n->contains(ip("10.1.2.3")));
    EXPECT_TRUE(n->contains(ip("255.255.255.255")));
  }
}

TEST(Ipv4Net, MalformedEntriesAreRefused) {
  for (const char* t : {"", "192.168.10.300", "192.168.10", "10.0.0.0/33", "10.0.0.0/", "10.0.0.0/-1", "10.0.0.0/8/8",
                        "10.0.0.0/ 8", "host.example", "::1", "ANY"})
    EXPECT_FALSE(parseIpv4Net(t)) << t;
}

}  // namespace
}  // namespace picker
