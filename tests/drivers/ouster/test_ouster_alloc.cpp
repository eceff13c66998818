// The hot path allocates nothing once the decoder is built: heap allocations are counted around
// feed/poll/flush in steady state, with a sink that takes frames by swap (the pipeline's path).

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include "common/alloc_counter.hpp"
#include "ldn/drivers/ouster/decoder.hpp"
#include "ldn/drivers/ouster/encoder.hpp"
#include "ouster_test_util.hpp"

namespace {

namespace os = ldn::drivers::ouster;

/// Takes each frame by swapping in a spare of the same geometry; remembers only counters.
class SwapSink final : public ldn::drivers::FrameSink {
 public:
  explicit SwapSink(const ldn::core::RangeImageGeometry& g) : spare_(g) {}
  void on_frame(ldn::core::RangeImage& frame) noexcept override {
    frame.swap(spare_);
    ++frames;
    last_valid = spare_.count_valid();
    last_complete = spare_.info.complete;
  }
  std::uint32_t frames = 0;
  std::size_t last_valid = 0;
  bool last_complete = false;

 private:
  ldn::core::RangeImage spare_;
};

TEST(OusterHotPath, NoAllocationAfterConstruction) {
  const auto m =
      ldn::test::ouster::synthetic_metadata(os::Profile::kRng19Rfl8Sig16Nir16Dual, 1024, 32);
  const os::Encoder enc(m);
  ldn::core::RangeImage img({32, 1024, 2});
  for (std::uint32_t c = 0; c < 1024; ++c) {
    img.set_column(c, 1000 + c * 97'656);
    for (std::uint32_t r = 0; r < 32; ++r) {
      img.set_pixel(img.index(0, r, c), 5.0f + r, 0, 0, 0, 10, ldn::core::ReturnType::kFirst, 0);
    }
  }
  std::vector<std::vector<std::uint8_t>> frames(3);
  for (std::uint32_t k = 0; k < 3; ++k) {
    auto h = enc.default_header();
    h.frame_id = 100 + k;
    ASSERT_TRUE(enc.encode(img, h, frames[k]));
  }
  auto dec = os::make_decoder(m);
  SwapSink sink(dec->sensor().geometry);
  const std::size_t n = enc.packet_size();
  auto feed_frame = [&](const std::vector<std::uint8_t>& bytes, bool skip_one) {
    for (std::size_t off = 0; off < bytes.size(); off += n) {
      if (skip_one && off == 5 * n) continue;
      (void)dec->feed(std::span<const std::uint8_t>(bytes.data() + off, n), 0, sink);
    }
  };
  feed_frame(frames[0], false);  // warm-up
  ASSERT_EQ(sink.frames, 1u);

  const std::uint64_t before = ldn::test::allocation_count();
  feed_frame(frames[1], true);  // lossy frame, completed by the cache overflow / flush below
  // Early packets of the next frame go to the cache, then the rest completes it.
  feed_frame(frames[2], false);
  dec->poll(10'000'000'000, sink);
  dec->flush(sink);
  const std::uint64_t after = ldn::test::allocation_count();

  EXPECT_EQ(after - before, 0u) << "operator new called on the hot path";
  EXPECT_EQ(sink.frames, 3u);
  EXPECT_TRUE(sink.last_complete);
  EXPECT_EQ(sink.last_valid, 32u * 1024u);
}

}  // namespace
