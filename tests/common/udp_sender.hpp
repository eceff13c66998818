#pragma once
// A plain sending UDP socket, optionally bound to a given local address (127.0.0.2 and the
// rest of 127/8 stand for other hosts on loopback), for tests that feed a receiver.

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdint>
#include <span>

#include "ldn/drivers/io/udp_packet.hpp"

namespace ldn::test {

class UdpSender {
 public:
  explicit UdpSender(const char* bind_ip = nullptr) {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    if (bind_ip != nullptr) {
      sockaddr_in local{};
      local.sin_family = AF_INET;
      local.sin_addr.s_addr = htonl(drivers::io::parse_ipv4(bind_ip));
      bound_ = ::bind(fd_, reinterpret_cast<sockaddr*>(&local), sizeof(local)) == 0;
    }
  }
  ~UdpSender() { ::close(fd_); }
  UdpSender(const UdpSender&) = delete;
  UdpSender& operator=(const UdpSender&) = delete;

  bool send(std::span<const std::uint8_t> bytes, std::uint16_t port,
            const char* to = "127.0.0.1") const {
    sockaddr_in dst{};
    dst.sin_family = AF_INET;
    dst.sin_port = htons(port);
    dst.sin_addr.s_addr = htonl(drivers::io::parse_ipv4(to));
    return ::sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<sockaddr*>(&dst),
                    sizeof(dst)) == static_cast<ssize_t>(bytes.size());
  }
  [[nodiscard]] std::uint16_t port() const {
    sockaddr_in local{};
    socklen_t size = sizeof(local);
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&local), &size);
    return ntohs(local.sin_port);
  }
  [[nodiscard]] int fd() const { return fd_; }
  [[nodiscard]] bool bound() const { return bound_; }

 private:
  int fd_ = -1;
  bool bound_ = false;
};

}  // namespace ldn::test
