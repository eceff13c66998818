#include "ldn/drivers/ouster/vendor.hpp"

#include <strings.h>

#include <string>
#include <utility>

#include "ldn/drivers/ouster/decoder.hpp"
#include "ldn/drivers/ouster/metadata.hpp"

namespace ldn::drivers::ouster {
namespace {

constexpr std::string_view kModels[] = {"OS-0-32", "OS-0-64",  "OS-0-128", "OS-1-16",
                                        "OS-1-32", "OS-1-64",  "OS-1-128", "OS-2-32",
                                        "OS-2-64", "OS-2-128", "OS-1-32-G"};

/// The metadata files of a stream; each binds to the first sensor whose packets fit it.
class OusterStreams final : public VendorStreams {
 public:
  explicit OusterStreams(const RouterOptions& options)
      : keep_second_return_(options.keep_second_return), gap_timeout_s_(options.gap_timeout_s) {
    for (const auto& path : options.metadata) {
      Candidate candidate;
      candidate.metadata = load_metadata(path);
      candidate.lidar_packet_size = lidar_packet_size(candidate.metadata);
      candidates_.push_back(std::move(candidate));
    }
  }

  bool claims(std::span<const std::uint8_t> payload) const noexcept override {
    for (const auto& candidate : candidates_) {
      if (!candidate.bound && candidate.lidar_packet_size == payload.size()) return true;
    }
    return false;
  }

  bool is_lidar(std::span<const std::uint8_t> payload) const noexcept override {
    for (const auto& candidate : candidates_) {
      if (candidate.lidar_packet_size == payload.size()) return true;
    }
    return false;
  }

  std::unique_ptr<Decoder> make_decoder(
      std::span<const std::span<const std::uint8_t>> lidar_packets, std::uint16_t port,
      std::uint32_t sensor_id, std::vector<std::string>& /*warnings*/) override {
    // The first unbound metadata whose packet size fits, preferring a port match.
    const std::size_t size = lidar_packets.front().size();
    Candidate* match = nullptr;
    for (auto& candidate : candidates_) {
      if (candidate.bound || candidate.lidar_packet_size != size) continue;
      if (match == nullptr || candidate.metadata.udp_port_lidar == port) match = &candidate;
    }
    if (match == nullptr) return nullptr;
    DecoderConfig config;
    config.keep_second_return = keep_second_return_;
    config.gap_timeout_s = gap_timeout_s_;
    config.sensor_id = sensor_id;
    auto decoder = ouster::make_decoder(match->metadata, config);
    match->bound = true;
    return decoder;
  }

 private:
  struct Candidate {
    SensorMetadata metadata;
    std::size_t lidar_packet_size = 0;
    bool bound = false;
  };
  std::vector<Candidate> candidates_;
  bool keep_second_return_ = true;
  double gap_timeout_s_ = 0.2;
};

bool accepts_model(std::string_view model) {
  for (const auto name : kModels) {
    if (name.size() == model.size() && strncasecmp(name.data(), model.data(), model.size()) == 0) {
      return true;
    }
  }
  return false;
}

std::string side_file_required(std::string_view model) {
  return "required for Ouster sensors (" + std::string(model) + ")";
}

std::optional<core::RangeImageGeometry> expected_geometry(const RouterOptions& options,
                                                          std::string_view /*return_mode*/) {
  if (options.metadata.empty()) return std::nullopt;
  DecoderConfig config;
  config.keep_second_return = options.keep_second_return;
  return ouster::make_decoder(load_metadata(options.metadata.front()), config)->sensor().geometry;
}

}  // namespace

const VendorDescription& vendor() noexcept {
  static const VendorDescription description{
      "ouster",
      kModels,
      accepts_model,
      SideFile::kMetadata,
      side_file_required,
      [](const RouterOptions& options) -> std::unique_ptr<VendorStreams> {
        return std::make_unique<OusterStreams>(options);
      },
      expected_geometry,
  };
  return description;
}

}  // namespace ldn::drivers::ouster
