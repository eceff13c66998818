// Ouster datagrams (lidar and IMU packets of every profile) through OusterDecoder::feed/poll/
// flush, on the synthetic sensor of the decoder tests. Option byte: profile (bits 0-2),
// 1024 instead of 512 columns (bit 3), a column window (bit 4), first return only (bit 5), no
// serial check (bit 6), poll after every packet (bit 7).
#include <array>
#include <exception>
#include <vector>

#include "../tests/drivers/ouster/ouster_test_util.hpp"
#include "fuzz_input.hpp"
#include "ldn/drivers/ouster/decoder.hpp"

namespace {

namespace os = ldn::drivers::ouster;

constexpr const auto& kProfiles = ldn::test::ouster::kAllProfiles;

class DiscardFrames final : public ldn::drivers::FrameSink {
 public:
  void on_frame(ldn::core::RangeImage& frame) noexcept override { (void)frame; }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ldn::fuzz::FuzzInput input(data, size);
  const std::uint8_t options = input.take_byte();
  const std::uint32_t cols = (options & 0x08u) != 0 ? 1024 : 512;
  const std::array<std::uint32_t, 2> window = (options & 0x10u) != 0
                                                  ? std::array<std::uint32_t, 2>{cols - 40, 200}
                                                  : std::array<std::uint32_t, 2>{0, 0};
  const os::SensorMetadata metadata = ldn::test::ouster::synthetic_metadata(
      kProfiles[(options & 7u) % kProfiles.size()], cols, 16, window);
  os::DecoderConfig config;
  config.keep_second_return = (options & 0x20u) == 0;
  config.check_serial = (options & 0x40u) == 0;
  std::unique_ptr<os::OusterDecoder> decoder;
  try {
    decoder = os::make_decoder(metadata, config);
  } catch (const std::exception&) {
    return 0;
  }
  DiscardFrames sink;
  std::int64_t now_ns = 1'700'000'000'000'000'000LL;
  while (auto packet = input.next_record()) {
    now_ns += 1'000'000;
    decoder->feed(*packet, now_ns, sink);
    if ((options & 0x80u) != 0) decoder->poll(now_ns, sink);
  }
  decoder->poll(now_ns + 1'000'000'000, sink);
  decoder->flush(sink);
  return 0;
}
