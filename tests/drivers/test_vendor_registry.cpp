// A vendor that lives in this file only, registered from here: the proof that a new vendor is its
// own code plus one registry entry. Its datagrams reach its decoder through the router, its model
// passes configuration validation, and the factory builds its router options and geometry,
// without a line of the drivers, rt or apps knowing it.
//
// The "ACME-4" wire format: 24 bytes, "ACME", frame number (u16 LE), column (u16 LE), then the
// ranges of the column's 4 rows in millimetres (u32 LE); 8 columns per frame.
#include <gtest/gtest.h>

#include <array>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/datagrams.hpp"
#include "ldn/drivers/frame_collector.hpp"
#include "ldn/drivers/stream_router.hpp"
#include "ldn/drivers/vendor_registry.hpp"
#include "ldn/rt/config.hpp"
#include "ldn/rt/factory.hpp"

namespace ldn::test {
namespace {

constexpr std::size_t kAcmePacketSize = 24;
constexpr std::uint32_t kAcmeRows = 4;
constexpr std::uint32_t kAcmeCols = 8;
constexpr core::RangeImageGeometry kAcmeGeometry{kAcmeRows, kAcmeCols, 1};

std::uint16_t load_u16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}

std::uint32_t load_u32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}

bool is_acme(std::span<const std::uint8_t> payload) {
  return payload.size() == kAcmePacketSize && std::memcmp(payload.data(), "ACME", 4) == 0;
}

/// One column per packet; a frame is released when the next one begins, or at flush.
class AcmeDecoder final : public drivers::Decoder {
 public:
  explicit AcmeDecoder(std::uint32_t sensor_id) : frame_(kAcmeGeometry) {
    info_.vendor = "acme";
    info_.model = "ACME-4";
    info_.geometry = kAcmeGeometry;
    frame_.info.sensor_id = sensor_id;
  }

  const drivers::SensorInfo& sensor() const noexcept override { return info_; }

  drivers::PacketStatus feed(std::span<const std::uint8_t> payload, std::int64_t receive_time_ns,
                             drivers::FrameSink& sink) noexcept override {
    drivers::PacketStatus status = drivers::PacketStatus::kOk;
    if (payload.size() != kAcmePacketSize) {
      status = drivers::PacketStatus::kWrongSize;
    } else if (!is_acme(payload) || load_u16(payload.data() + 6) >= kAcmeCols) {
      status = drivers::PacketStatus::kMalformed;
    }
    stats_.count(status);
    if (status != drivers::PacketStatus::kOk) return status;
    const std::uint16_t frame_number = load_u16(payload.data() + 4);
    if (started_ && frame_number != frame_number_) release(sink);
    if (!started_ || frame_number != frame_number_) frame_.info.start_time_ns = receive_time_ns;
    started_ = true;
    frame_number_ = frame_number;
    const std::uint16_t col = load_u16(payload.data() + 6);
    frame_.set_column(col, receive_time_ns);
    frame_.info.end_time_ns = receive_time_ns;
    ++frame_.info.packets_received;
    for (std::uint32_t row = 0; row < kAcmeRows; ++row) {
      const float range = static_cast<float>(load_u32(payload.data() + 8 + 4 * row)) * 1e-3f;
      if (range > 0.0f) {
        frame_.set_pixel(frame_.index(0, row, col), range, range, 0.0f, 0.0f, 0.0f,
                         core::ReturnType::kSingle, 0);
      }
    }
    return status;
  }

  void poll(std::int64_t /*now_ns*/, drivers::FrameSink& /*sink*/) noexcept override {}

  void flush(drivers::FrameSink& sink) noexcept override {
    if (started_) release(sink);
    started_ = false;
  }

  const drivers::DecoderStats& stats() const noexcept override { return stats_; }

 private:
  void release(drivers::FrameSink& sink) noexcept {
    frame_.info.frame_id = frame_number_;
    frame_.info.packets_expected = kAcmeCols;
    frame_.info.columns_missing = frame_.count_missing_columns();
    frame_.info.complete = frame_.info.columns_missing == 0;
    ++(frame_.info.complete ? stats_.frames_complete : stats_.frames_partial);
    sink.on_frame(frame_);
    const std::uint32_t sensor_id = frame_.info.sensor_id;
    frame_.clear();
    frame_.info = core::FrameInfo{};
    frame_.info.sensor_id = sensor_id;
  }

  drivers::SensorInfo info_;
  drivers::DecoderStats stats_;
  core::RangeImage frame_;
  bool started_ = false;
  std::uint16_t frame_number_ = 0;
};

class AcmeStreams final : public drivers::VendorStreams {
 public:
  bool claims(std::span<const std::uint8_t> payload) const noexcept override {
    return is_acme(payload);
  }
  bool is_lidar(std::span<const std::uint8_t> payload) const noexcept override {
    return is_acme(payload);
  }
  std::unique_ptr<drivers::Decoder> make_decoder(
      std::span<const std::span<const std::uint8_t>> /*lidar_packets*/, std::uint16_t /*port*/,
      std::uint32_t sensor_id, std::vector<std::string>& /*warnings*/) override {
    return std::make_unique<AcmeDecoder>(sensor_id);
  }
};

constexpr std::string_view kAcmeModels[] = {"ACME-4"};

drivers::VendorDescription acme_description() {
  drivers::VendorDescription acme;
  acme.name = "acme";
  acme.models = kAcmeModels;
  acme.accepts_model = [](std::string_view model) { return model == "ACME-4"; };
  acme.side_file_required = [](std::string_view) { return std::string(); };
  acme.make_streams = [](const drivers::RouterOptions&) -> std::unique_ptr<drivers::VendorStreams> {
    return std::make_unique<AcmeStreams>();
  };
  acme.expected_geometry = [](const drivers::RouterOptions& options,
                              std::string_view) -> std::optional<core::RangeImageGeometry> {
    if (options.model != "ACME-4") return std::nullopt;
    return kAcmeGeometry;
  };
  return acme;
}

/// Registers the vendor once for the whole binary.
void register_acme() {
  static const bool registered = [] {
    drivers::register_vendor(acme_description());
    return true;
  }();
  (void)registered;
}

/// `frames` frames of 8 columns from one source; row r of column c at (frame + 1) m + c cm + r mm.
std::vector<Datagram> acme_datagrams(std::uint16_t frames, std::uint32_t src_ip) {
  std::vector<Datagram> out;
  std::int64_t time_ns = 1'000'000'000;
  for (std::uint16_t f = 0; f < frames; ++f) {
    for (std::uint16_t c = 0; c < kAcmeCols; ++c) {
      Datagram d;
      d.payload.assign(kAcmePacketSize, 0);
      std::memcpy(d.payload.data(), "ACME", 4);
      d.payload[4] = static_cast<std::uint8_t>(f);
      d.payload[6] = static_cast<std::uint8_t>(c);
      for (std::uint32_t r = 0; r < kAcmeRows; ++r) {
        const std::uint32_t mm = 1000u * (f + 1u) + 10u * c + r;
        for (int b = 0; b < 4; ++b) {
          d.payload[8 + 4 * r + b] = static_cast<std::uint8_t>(mm >> (8 * b));
        }
      }
      d.time_ns = time_ns;
      time_ns += 1'000'000;
      d.src_ip = src_ip;
      d.dst_port = 4000;
      out.push_back(std::move(d));
    }
  }
  return out;
}

void route_all(drivers::StreamRouter& router, const std::vector<Datagram>& datagrams,
               drivers::FrameCollector& frames) {
  for (const auto& d : datagrams) (void)router.route(d.packet(), frames);
  router.flush(frames);
}

TEST(VendorRegistry, BuiltInVendorsAreListedWithTheirModels) {
  const auto& all = drivers::vendors();
  ASSERT_GE(all.size(), 2u);
  EXPECT_EQ(all[0].name, "velodyne");
  EXPECT_EQ(all[1].name, "ouster");
  EXPECT_EQ(drivers::vendor_of_model("VLP-16"), &all[0]);
  EXPECT_EQ(drivers::vendor_of_model("OS-1-64"), &all[1]);
  EXPECT_EQ(drivers::vendor_of_model("vlp16"), nullptr);  // configurations spell names out
  EXPECT_EQ(drivers::vendor_accepting("vlp16"), &all[0]);
  EXPECT_EQ(drivers::vendor_of_model("VLP-99"), nullptr);
  EXPECT_NE(drivers::model_names().find("HDL-64E-S3"), std::string::npos);
  EXPECT_NE(all[0].side_file_required("HDL-64E-S3"), "");
  EXPECT_EQ(all[0].side_file_required("VLP-16"), "");
  EXPECT_EQ(all[1].side_file, drivers::SideFile::kMetadata);
}

TEST(VendorRegistry, RegisteredVendorsDatagramsAreClaimedAndDecodedIntoFrames) {
  register_acme();
  EXPECT_NE(drivers::model_names().find("ACME-4"), std::string::npos);
  auto datagrams = acme_datagrams(3, 0x0A000001);
  // Same size, not its magic: nobody's traffic.
  Datagram stranger = datagrams.front();
  std::memcpy(stranger.payload.data(), "NOPE", 4);
  stranger.src_ip = 0x0A000002;
  datagrams.push_back(stranger);

  drivers::StreamRouter router(drivers::RouterOptions{});
  drivers::FrameCollector frames;
  route_all(router, datagrams, frames);

  ASSERT_EQ(router.sensors().size(), 1u);
  const auto& sensor = router.sensors().front();
  EXPECT_EQ(sensor.address, 0x0A000001u);
  EXPECT_EQ(sensor.decoder->sensor().vendor, "acme");
  EXPECT_EQ(sensor.decoder->stats().packets_decoded, 3u * kAcmeCols);
  ASSERT_EQ(router.unrouted().size(), 1u);
  EXPECT_EQ(router.unrouted().front().address, 0x0A000002u);

  ASSERT_EQ(frames.frames.size(), 3u);
  for (std::uint32_t f = 0; f < 3; ++f) {
    const core::RangeImage& frame = frames.frames[f];
    EXPECT_TRUE(frame.info.complete) << "frame " << f;
    EXPECT_EQ(frame.count_valid(), std::size_t{kAcmeRows} * kAcmeCols);
    EXPECT_FLOAT_EQ(frame.range_m[frame.index(0, 3, 5)], (1000.0f * (f + 1) + 53.0f) * 1e-3f);
  }
}

TEST(VendorRegistry, RegisteredVendorsModelPassesConfigurationAndFactory) {
  register_acme();
  const rt::Config config = rt::parse_config("sensor: {model: ACME-4, port: 4000}\n", "acme.yaml");
  EXPECT_EQ(config.sensor.model, "ACME-4");
  const drivers::RouterOptions options = rt::router_options(config.sensor);
  EXPECT_EQ(options.model, "ACME-4");
  const auto geometry = rt::expected_geometry(config.sensor);
  ASSERT_TRUE(geometry.has_value());
  EXPECT_EQ(*geometry, kAcmeGeometry);

  // The model override reaches the router, which accepts it, and the stream decodes.
  drivers::StreamRouter router(options);
  drivers::FrameCollector frames;
  route_all(router, acme_datagrams(1, 0x0A000001), frames);
  ASSERT_EQ(frames.frames.size(), 1u);
  EXPECT_TRUE(frames.frames.front().info.complete);

  // Models of no vendor are still refused, by both.
  EXPECT_THROW((void)rt::parse_config("sensor: {model: ACME-5}\n", "acme.yaml"),
               std::runtime_error);
  drivers::RouterOptions unknown;
  unknown.model = "ACME-5";
  EXPECT_THROW(drivers::StreamRouter{unknown}, std::runtime_error);
}

TEST(VendorRegistry, RegistrationRefusesTakenNamesAndModels) {
  register_acme();
  EXPECT_THROW(drivers::register_vendor(acme_description()), std::invalid_argument);
  drivers::VendorDescription copycat = acme_description();
  copycat.name = "copycat";
  constexpr static std::string_view kTaken[] = {"VLP-16"};
  copycat.models = kTaken;
  EXPECT_THROW(drivers::register_vendor(copycat), std::invalid_argument);
  drivers::VendorDescription incomplete;
  incomplete.name = "incomplete";
  EXPECT_THROW(drivers::register_vendor(incomplete), std::invalid_argument);
}

}  // namespace
}  // namespace ldn::test
