// ouster-sdk's *_digest.json hold an MD5 per decoded field of each scan (the staggered image in
// beam order, column = measurement_id, in the field's own integer type). Reproducing them from the
// driver's destaggered output is the strongest check that every range landed in the right pixel.
//
// Reproduced: RANGE (uint32 mm, H x W), RANGE2 for dual profiles, TIMESTAMP (uint64 per column).
// Not reproduced: REFLECTIVITY, because the range image keeps no reflectivity for pixels without
// a return (the vendor does), and SIGNAL / NEAR_IR / FLAGS, which the range image does not carry.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/test_data.hpp"
#include "ldn/drivers/frame_collector.hpp"
#include "ldn/drivers/io/pcap.hpp"
#include "ldn/drivers/ouster/decoder.hpp"
#include "ouster_test_util.hpp"

#if defined(LDN_HAVE_OPENSSL_MD5)
#include <openssl/evp.h>
#endif

namespace os = ldn::drivers::ouster;

namespace {

#if defined(LDN_HAVE_OPENSSL_MD5)
std::string md5_hex(const void* data, std::size_t size) {
  unsigned char out[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(data, size, out, &len, EVP_md5(), nullptr);
  static const char* hex = "0123456789abcdef";
  std::string s;
  for (unsigned int i = 0; i < len; ++i) {
    s += hex[out[i] >> 4];
    s += hex[out[i] & 15];
  }
  return s;
}
#endif

struct DigestCase {
  const char* stem;  // pcap, json and digest share it
};

class OusterDigest : public ::testing::TestWithParam<DigestCase> {};

TEST_P(OusterDigest, RangeAndTimestampMatchVendorDigest) {
#if !defined(LDN_HAVE_OPENSSL_MD5)
  GTEST_SKIP() << "built without OpenSSL: no MD5 to compare with the vendor digests";
#else
  const std::string stem = GetParam().stem;
  const auto dir = ldn::test::shared_data("ouster/pcaps");
  LDN_REQUIRE_SHARED_DATA(dir / (stem + "_digest.json"));
  std::ifstream in(dir / (stem + "_digest.json"));
  const auto digest = nlohmann::json::parse(in);
  const auto& scan = digest.at("scans").at(0);

  const auto meta = os::load_metadata(dir / (stem + ".json"));
  auto dec = os::make_decoder(meta);
  ldn::drivers::FrameCollector sink;
  ldn::drivers::io::PcapReader reader(dir / (stem + ".pcap"));
  ldn::drivers::io::UdpPacket p;
  while (reader.next(p)) (void)dec->feed(p.payload, p.timestamp_ns, sink);
  dec->flush(sink);
  ASSERT_FALSE(sink.frames.empty());
  const auto& f = sink.frames[0];
  EXPECT_EQ(std::to_string(static_cast<std::uint16_t>(f.info.frame_id)),
            scan.at("FRAME_ID").get<std::string>());

  const std::uint32_t h = f.rows();
  const std::uint32_t w = f.cols();
  const auto& rows = dec->rows();
  auto staggered_range = [&](std::uint32_t layer) {
    std::vector<std::uint32_t> out(static_cast<std::size_t>(h) * w, 0);
    for (std::uint32_t b = 0; b < h; ++b) {
      for (std::uint32_t mid = 0; mid < w; ++mid) {
        const auto s = static_cast<int>(w);
        const auto dst = static_cast<std::uint32_t>(
            ((static_cast<int>(mid) + meta.pixel_shift_by_row[b]) % s + s) % s);
        const float r = f.range_m[f.index(layer, rows[b], dst)];
        out[static_cast<std::size_t>(b) * w + mid] =
            static_cast<std::uint32_t>(std::lround(r * 1000.0));
      }
    }
    return out;
  };
  const auto r1 = staggered_range(0);
  EXPECT_EQ(md5_hex(r1.data(), r1.size() * 4), scan.at("RANGE").get<std::string>());
  if (scan.contains("RANGE2")) {
    ASSERT_EQ(f.layers(), 2u);
    const auto r2 = staggered_range(1);
    EXPECT_EQ(md5_hex(r2.data(), r2.size() * 4), scan.at("RANGE2").get<std::string>());
  }
  std::vector<std::uint64_t> ts(w);
  for (std::uint32_t mid = 0; mid < w; ++mid)
    ts[mid] = static_cast<std::uint64_t>(f.column_time_ns[mid]);
  EXPECT_EQ(md5_hex(ts.data(), ts.size() * 8), scan.at("TIMESTAMP").get<std::string>());
#endif
}

INSTANTIATE_TEST_SUITE_P(Captures, OusterDigest,
                         ::testing::Values(DigestCase{"OS-1-32-G_v2.1.1_1024x10"},
                                           DigestCase{"OS-2-32-U0_v2.0.0_1024x10"},
                                           DigestCase{"OS-2-128-U1_v2.3.0_1024x10"},
                                           DigestCase{"OS-0-32-U1_v2.2.0_1024x10"},
                                           DigestCase{"OS-0-128-U1_v2.3.0_1024x10"}),
                         [](const ::testing::TestParamInfo<DigestCase>& info) {
                           std::string n = info.param.stem;
                           for (auto& ch : n) {
                             if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
                           }
                           return n;
                         });

}  // namespace
