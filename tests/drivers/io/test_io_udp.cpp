#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/alloc_counter.hpp"
#include "common/udp_sender.hpp"
#include "io_test_util.hpp"
#include "ldn/drivers/io/udp_receiver.hpp"

namespace io = ldn::drivers::io;
using ldn::test::io::pattern;
using namespace std::chrono_literals;

namespace {

using Sender = ldn::test::UdpSender;

io::UdpReceiverConfig loopback_config() {
  io::UdpReceiverConfig config;
  config.bind_address = "127.0.0.1";
  config.port = 0;
  config.rcvbuf_bytes = 1 << 20;
  return config;
}

std::int64_t realtime_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

TEST(UdpReceiver, ReceivesDatagramsWithAddressesAndKernelTimestamps) {
  io::UdpReceiver receiver(loopback_config());
  ASSERT_NE(receiver.port(), 0);
  Sender sender;
  for (std::uint32_t i = 0; i < 5; ++i) ASSERT_TRUE(sender.send(pattern(1206, i), receiver.port()));
  const std::int64_t after_send = realtime_ns();
  io::UdpPacket packet;
  for (std::uint32_t i = 0; i < 5; ++i) {
    ASSERT_TRUE(receiver.receive(packet, 1000ms));
    EXPECT_EQ(std::vector<std::uint8_t>(packet.payload.begin(), packet.payload.end()),
              pattern(1206, i));
    EXPECT_EQ(packet.src_ip, io::parse_ipv4("127.0.0.1"));
    EXPECT_EQ(packet.dst_ip, io::parse_ipv4("127.0.0.1"));
    EXPECT_EQ(packet.src_port, sender.port());
    EXPECT_EQ(packet.dst_port, receiver.port());
    // Wall-clock receive time (kernel or user space): same epoch as the system clock.
    EXPECT_LT(std::abs(packet.timestamp_ns - after_send), 60'000'000'000LL);
  }
  EXPECT_EQ(receiver.stats().packets, 5U);
  EXPECT_EQ(receiver.stats().bytes, 5U * 1206U);
  EXPECT_EQ(receiver.stats().kernel_drops, 0U);
}

TEST(UdpReceiver, LargestDatagramFitsTheBuffer) {
  io::UdpReceiver receiver(loopback_config());
  Sender sender;
  const auto payload = pattern(65507, 8);
  ASSERT_TRUE(sender.send(payload, receiver.port()));
  io::UdpPacket packet;
  ASSERT_TRUE(receiver.receive(packet, 1000ms));
  EXPECT_EQ(std::vector<std::uint8_t>(packet.payload.begin(), packet.payload.end()), payload);
  EXPECT_EQ(receiver.stats().truncated, 0U);
}

TEST(UdpReceiver, TimeoutReturnsFalse) {
  io::UdpReceiver receiver(loopback_config());
  io::UdpPacket packet;
  EXPECT_FALSE(receiver.receive(packet, 20ms));
  EXPECT_FALSE(receiver.receive(packet, 0ms));
  EXPECT_EQ(receiver.stats().packets, 0U);
}

TEST(UdpReceiver, SourceFilterRejectsOtherSenders) {
  auto config = loopback_config();
  config.bind_address = "0.0.0.0";
  config.source_address = "127.0.0.2";
  io::UdpReceiver receiver(config);
  Sender wrong;  // from 127.0.0.1
  ASSERT_TRUE(wrong.send(pattern(100, 1), receiver.port()));
  io::UdpPacket packet;
  EXPECT_FALSE(receiver.receive(packet, 50ms));
  EXPECT_EQ(receiver.stats().filtered_out, 1U);

  Sender right("127.0.0.2");
  if (!right.bound()) GTEST_SKIP() << "cannot bind a sender to 127.0.0.2 here";
  ASSERT_TRUE(wrong.send(pattern(100, 1), receiver.port()));
  ASSERT_TRUE(right.send(pattern(100, 2), receiver.port()));
  ASSERT_TRUE(receiver.receive(packet, 1000ms));
  EXPECT_EQ(packet.src_ip, io::parse_ipv4("127.0.0.2"));
  EXPECT_EQ(std::vector<std::uint8_t>(packet.payload.begin(), packet.payload.end()),
            pattern(100, 2));
  EXPECT_EQ(receiver.stats().filtered_out, 2U);
  EXPECT_EQ(receiver.stats().packets, 1U);
}

TEST(UdpReceiver, BindingAPortTwiceFailsClearly) {
  io::UdpReceiver first(loopback_config());
  auto config = loopback_config();
  config.port = first.port();
  try {
    io::UdpReceiver second(config);
    FAIL() << "second bind succeeded";
  } catch (const std::runtime_error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("cannot bind 127.0.0.1:" + std::to_string(first.port())),
              std::string::npos)
        << message;
    EXPECT_NE(message.find("in use"), std::string::npos) << message;
  }
}

TEST(UdpReceiver, BadAddressesFailClearly) {
  auto config = loopback_config();
  config.bind_address = "300.1.2.3";
  try {
    io::UdpReceiver receiver(config);
    FAIL() << "bad address accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bind_address"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("300.1.2.3"), std::string::npos) << e.what();
  }
  config = loopback_config();
  config.multicast_group = "10.0.0.1";  // not a multicast address
  EXPECT_THROW(io::UdpReceiver{config}, std::runtime_error);
  config = loopback_config();
  config.bind_address = "192.0.2.1";  // TEST-NET: not an address of this host
  EXPECT_THROW(io::UdpReceiver{config}, std::runtime_error);
}

TEST(UdpReceiver, ReceiveBufferIsEnlargedOrWarnedAbout) {
  auto config = loopback_config();
  config.rcvbuf_bytes = std::size_t{64} << 20;  // above a default net.core.rmem_max
  io::UdpReceiver receiver(config);
  if (receiver.warnings().empty()) {
    // Granted (rmem_max large enough, or SO_RCVBUFFORCE as root); Linux reports double.
    EXPECT_GE(receiver.rcvbuf_bytes(), 2 * config.rcvbuf_bytes);
  } else {
    bool mentions_rmem_max = false;
    for (const auto& w : receiver.warnings()) {
      mentions_rmem_max |= w.find("net.core.rmem_max") != std::string::npos;
    }
    EXPECT_TRUE(mentions_rmem_max) << receiver.warnings().front();
    EXPECT_LT(receiver.rcvbuf_bytes(), 2 * config.rcvbuf_bytes);
  }
}

TEST(UdpReceiver, KernelDropsAreCounted) {
  auto config = loopback_config();
  config.rcvbuf_bytes = 4096;  // tiny on purpose: a burst must overflow it
  io::UdpReceiver receiver(config);
  Sender sender;
  for (int i = 0; i < 200; ++i) ASSERT_TRUE(sender.send(pattern(1200, 1), receiver.port()));
  io::UdpPacket packet;
  std::uint64_t received = 0;
  while (receiver.receive(packet, 20ms)) ++received;
  EXPECT_GT(received, 0U);
  EXPECT_LT(received, 200U);
  // The kernel attaches the drop count current when a datagram was queued, so the drops of
  // the burst show up with the first datagram queued after it.
  ASSERT_TRUE(sender.send(pattern(1200, 2), receiver.port()));
  ASSERT_TRUE(receiver.receive(packet, 1000ms));
  ++received;
  EXPECT_EQ(receiver.stats().kernel_drops + received, 201U);
}

TEST(UdpReceiver, ReceiveAllocatesNothing) {
  io::UdpReceiver receiver(loopback_config());
  Sender sender;
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(sender.send(pattern(1206, 1), receiver.port()));
  io::UdpPacket packet;
  ASSERT_TRUE(receiver.receive(packet, 1000ms));  // warm-up
  const std::size_t before = ldn::test::allocation_count();
  int received = 1;
  while (received < 20 && receiver.receive(packet, 1000ms)) ++received;
  (void)receiver.receive(packet, 1ms);  // a timeout path too
  EXPECT_EQ(ldn::test::allocation_count(), before);
  EXPECT_EQ(received, 20);
}

TEST(UdpReceiver, MulticastOnLoopback) {
  auto config = loopback_config();
  config.bind_address = "0.0.0.0";
  config.multicast_group = "239.255.77.77";
  config.multicast_interface = "127.0.0.1";
  config.reuse_address = true;
  std::optional<io::UdpReceiver> receiver;
  try {
    receiver.emplace(config);
  } catch (const std::runtime_error& e) {
    GTEST_SKIP() << "multicast join refused by this kernel: " << e.what();
  }
  Sender sender;
  in_addr interface_address{};
  interface_address.s_addr = htonl(io::parse_ipv4("127.0.0.1"));
  const unsigned char loop = 1;
  if (::setsockopt(sender.fd(), IPPROTO_IP, IP_MULTICAST_IF, &interface_address,
                   sizeof(interface_address)) != 0 ||
      ::setsockopt(sender.fd(), IPPROTO_IP, IP_MULTICAST_LOOP, &loop, sizeof(loop)) != 0 ||
      !sender.send(pattern(500, 4), receiver->port(), "239.255.77.77")) {
    GTEST_SKIP() << "cannot send multicast on loopback here";
  }
  io::UdpPacket packet;
  if (!receiver->receive(packet, 500ms)) {
    GTEST_SKIP() << "multicast on loopback is not delivered in this sandbox";
  }
  EXPECT_EQ(packet.dst_ip, io::parse_ipv4("239.255.77.77"));
  EXPECT_EQ(std::vector<std::uint8_t>(packet.payload.begin(), packet.payload.end()),
            pattern(500, 4));
}

TEST(UdpReceiverConfigAddress, ParseAndFormatIpv4) {
  EXPECT_EQ(io::parse_ipv4("192.168.1.201"), 0xC0A801C9U);
  EXPECT_EQ(io::parse_ipv4("0.0.0.0"), 0U);
  EXPECT_EQ(io::parse_ipv4("255.255.255.255"), 0xFFFFFFFFU);
  EXPECT_EQ(io::format_ipv4(0xC0A801C9U), "192.168.1.201");
  EXPECT_EQ(io::format_ipv4(io::parse_ipv4("10.0.0.1")), "10.0.0.1");
  for (const char* bad : {"", "1.2.3", "1.2.3.4.5", "256.1.1.1", "1.2.3.4 ", " 1.2.3.4", "a.b.c.d",
                          "1..2.3", "1.2.3.", "0001.2.3.4", "-1.2.3.4"}) {
    SCOPED_TRACE(bad);
    try {
      (void)io::parse_ipv4(bad);
      ADD_FAILURE() << "accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("'") + bad + "'"), std::string::npos);
    }
  }
}

}  // namespace
