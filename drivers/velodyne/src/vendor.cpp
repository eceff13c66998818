#include "ldn/drivers/velodyne/vendor.hpp"

#include <array>
#include <stdexcept>

#include "ldn/drivers/velodyne/decoder.hpp"
#include "ldn/drivers/velodyne/model.hpp"
#include "ldn/drivers/velodyne/packet.hpp"

namespace ldn::drivers::velodyne {
namespace {

constexpr Model kModels[] = {Model::kVlp16,    Model::kVlp16HiRes, Model::kVlp32c, Model::kHdl32e,
                             Model::kHdl64eS2, Model::kHdl64eS3,   Model::kVls128};

const std::array<std::string_view, std::size(kModels)>& model_names() {
  static const auto names = [] {
    std::array<std::string_view, std::size(kModels)> out{};
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = model_name(kModels[i]);
    return out;
  }();
  return names;
}

class VelodyneStreams final : public VendorStreams {
 public:
  explicit VelodyneStreams(const RouterOptions& options)
      : options_(options), model_(model_from_name(options.model)) {
    if (!options_.calibration.empty() && !std::filesystem::exists(options_.calibration)) {
      throw std::runtime_error(options_.calibration.string() + ": no such file");
    }
  }

  bool claims(std::span<const std::uint8_t> payload) const noexcept override {
    // A 1206-byte datagram that no Velodyne layout explains is somebody else's traffic.
    return payload.size() == kDataPacketSize && (model_ || detect_model(payload).has_value());
  }

  std::size_t probe_packets() const noexcept override {
    return options_.rpm ? 1 : kRpmProbePackets;
  }

  bool is_lidar(std::span<const std::uint8_t> payload) const noexcept override {
    return payload.size() == kDataPacketSize;
  }

  std::unique_ptr<Decoder> make_decoder(
      std::span<const std::span<const std::uint8_t>> lidar_packets, std::uint16_t /*port*/,
      std::uint32_t sensor_id, std::vector<std::string>& warnings) override {
    DecoderConfig config;
    config.model = model_;
    config.calibration = options_.calibration;
    config.rpm = options_.rpm;
    config.cut_angle_deg = options_.cut_angle_deg;
    config.gap_timeout_s = options_.gap_timeout_s;
    config.dual = options_.keep_second_return ? DualReturnPolicy::kBothLayers
                                              : DualReturnPolicy::kStrongestOnly;
    config.sensor_id = sensor_id;
    auto decoder = velodyne::make_decoder(config, lidar_packets);
    for (const auto& warning : decoder->warnings()) warnings.push_back(warning);
    return decoder;
  }

 private:
  RouterOptions options_;
  std::optional<Model> model_;  ///< the override, when the options name a Velodyne model
};

std::string side_file_required(std::string_view model) {
  const auto m = model_from_name(model);
  if (m && requires_calibration(*m)) return "required for HDL-64E (every unit has its own table)";
  return "";
}

std::optional<core::RangeImageGeometry> expected_geometry(const RouterOptions& options,
                                                          std::string_view return_mode) {
  const auto model = model_from_name(options.model);
  if (!model || !options.rpm || return_mode == "auto") return std::nullopt;
  const ReturnMode mode = return_mode == "dual"   ? ReturnMode::kDual
                          : return_mode == "last" ? ReturnMode::kLast
                                                  : ReturnMode::kStrongest;
  DecoderConfig config;
  config.model = model;
  config.calibration = options.calibration;
  config.rpm = options.rpm;
  config.cut_angle_deg = options.cut_angle_deg;
  return VelodyneDecoder(config, *model, mode, *options.rpm).sensor().geometry;
}

}  // namespace

const VendorDescription& vendor() noexcept {
  static const VendorDescription description{
      "velodyne",
      model_names(),
      [](std::string_view model) { return model_from_name(model).has_value(); },
      SideFile::kCalibration,
      side_file_required,
      [](const RouterOptions& options) -> std::unique_ptr<VendorStreams> {
        return std::make_unique<VelodyneStreams>(options);
      },
      expected_geometry,
  };
  return description;
}

}  // namespace ldn::drivers::velodyne
