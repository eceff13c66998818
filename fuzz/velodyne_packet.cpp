// Velodyne datagrams (data and position packets of every model) through make_decoder() and
// VelodyneDecoder::feed/poll/flush. Option byte: model (bits 0-2), dual-return policy
// (bits 3-4), azimuth rule (bit 5), no reordering (bit 6), poll after every packet (bit 7).
#include <array>
#include <exception>
#include <vector>

#include "fuzz_input.hpp"
#include "ldn/drivers/velodyne/decoder.hpp"

namespace {

namespace vd = ldn::drivers::velodyne;

constexpr std::array<vd::Model, 7> kModels{
    vd::Model::kVlp16,    vd::Model::kVlp16HiRes, vd::Model::kVlp32c, vd::Model::kHdl32e,
    vd::Model::kHdl64eS2, vd::Model::kHdl64eS3,   vd::Model::kVls128};

class DiscardFrames final : public ldn::drivers::FrameSink {
 public:
  void on_frame(ldn::core::RangeImage& frame) noexcept override { (void)frame; }
};

vd::DecoderConfig config_of(std::uint8_t options) {
  vd::DecoderConfig config;
  config.model = kModels[(options & 7u) % kModels.size()];
  // The HDL-64E has no built-in table; the bundled capture's calibration stands in.
  if (vd::requires_calibration(*config.model))
    config.calibration = LDN_SOURCE_DIR "/config/calibration/hdl64e-ideal.yaml";
  config.dual = static_cast<vd::DualReturnPolicy>(((options >> 3) & 3u) % 3);
  config.azimuth_rule = (options & 0x20u) != 0 ? vd::AzimuthRule::kNebulaReference
                                               : vd::AzimuthRule::kFiringTime;
  config.reorder_window = (options & 0x40u) != 0 ? 0 : 8;
  // A coarse grid (several firings per column): every input opens, clears and releases whole
  // images, and at the sensors' own 1800-4000 columns that took most of each execution. The
  // parsing and frame assembly are the same; more returns land in occupied columns.
  config.columns = 256;
  return config;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ldn::fuzz::FuzzInput input(data, size);
  const std::uint8_t options = input.take_byte();
  std::vector<std::span<const std::uint8_t>> packets;
  while (auto record = input.next_record()) packets.push_back(*record);
  const std::span<const std::uint8_t>* first = nullptr;
  for (const auto& p : packets) {
    if (p.size() == vd::kDataPacketSize) {
      first = &p;
      break;
    }
  }
  if (first == nullptr) return 0;
  std::unique_ptr<vd::VelodyneDecoder> decoder;
  try {
    decoder = vd::make_decoder(config_of(options), *first);
  } catch (const std::exception&) {
    return 0;  // a first packet the decoder refuses to start from, with a message
  }
  DiscardFrames sink;
  std::int64_t now_ns = 1'700'000'000'000'000'000LL;
  for (const auto& p : packets) {
    now_ns += 1'000'000;  // faster than any model's packet rate: poll() releases on silence only
    decoder->feed(p, now_ns, sink);
    if ((options & 0x80u) != 0) decoder->poll(now_ns, sink);
  }
  decoder->poll(now_ns + 1'000'000'000, sink);
  decoder->flush(sink);
  return 0;
}
