// Writes the seed corpus of every fuzz target that the project can make itself: packets of
// every Velodyne model and Ouster profile from the encoders, small captures of every link type
// from PcapWriter, a KITTI scan and a safetensors file. Real files (captures, calibrations,
// metadata, configurations) are added by scripts/fuzz.sh from where they lie.
//   fuzz_make_seeds OUT_DIR   writes OUT_DIR/<target>/<name>
#include <array>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "../tests/drivers/ouster/ouster_test_util.hpp"
#include "fuzz_input.hpp"
#include "ldn/core/dataset/kitti.hpp"
#include "ldn/core/nn/safetensors.hpp"
#include "ldn/drivers/io/pcap.hpp"
#include "ldn/drivers/ouster/encoder.hpp"
#include "ldn/drivers/velodyne/encoder.hpp"

namespace {

namespace fs = std::filesystem;
namespace vd = ldn::drivers::velodyne;
namespace os = ldn::drivers::ouster;
namespace io = ldn::drivers::io;
using Bytes = std::vector<std::uint8_t>;

void write_seed(const fs::path& dir, const std::string& name, const void* data, std::size_t size) {
  fs::create_directories(dir);
  std::ofstream out(dir / name, std::ios::binary);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) throw std::runtime_error((dir / name).string() + ": cannot write");
}

// The option byte's model bits follow velodyne_packet.cpp's table.
void velodyne_seeds(const fs::path& dir) {
  constexpr std::array<vd::Model, 7> kModels{
      vd::Model::kVlp16,    vd::Model::kVlp16HiRes, vd::Model::kVlp32c, vd::Model::kHdl32e,
      vd::Model::kHdl64eS2, vd::Model::kHdl64eS3,   vd::Model::kVls128};
  for (std::uint8_t m = 0; m < kModels.size(); ++m) {
    for (const vd::ReturnMode mode : {vd::ReturnMode::kStrongest, vd::ReturnMode::kDual}) {
      vd::EncoderConfig ec;
      ec.model = kModels[m];
      ec.return_mode = mode;
      ec.start_time_ns = 1'700'000'000'000'000'000LL;
      if (vd::requires_calibration(ec.model))
        ec.calibration =
            vd::load_calibration(LDN_SOURCE_DIR "/config/calibration/hdl64e-ideal.yaml");
      vd::Encoder encoder(ec);
      vd::RawFirings raw;
      const std::uint32_t lasers = vd::laser_count(ec.model);
      raw.cycles = 24 * vd::cycles_per_packet(ec.model, mode);
      raw.distance.assign(raw.cycles * lasers, 2500);
      raw.intensity.assign(raw.cycles * lasers, 40);
      raw.last_distance.assign(raw.cycles * lasers, 3000);
      raw.last_intensity.assign(raw.cycles * lasers, 20);
      Bytes seed{m};
      for (const vd::EncodedPacket& p : encoder.encode_firings(raw))
        ldn::fuzz::append_record(seed, p.bytes);
      write_seed(dir, std::string(vd::model_name(ec.model)) + "-" + vd::return_mode_name(mode),
                 seed.data(), seed.size());
    }
  }
  // A position packet (GPRMC at byte 206) after one data packet of a VLP-16.
  Bytes position(vd::kPositionPacketSize, 0);
  const std::string sentence =
      "$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A\r\n";
  std::copy(sentence.begin(), sentence.end(), position.begin() + 206);
  position[202] = 2;
  vd::EncoderConfig ec;
  vd::Encoder encoder(ec);
  vd::RawFirings raw;
  raw.cycles = 2 * vd::cycles_per_packet(ec.model, ec.return_mode);
  raw.distance.assign(raw.cycles * 16, 1000);
  raw.intensity.assign(raw.cycles * 16, 10);
  Bytes seed{0};
  ldn::fuzz::append_record(seed, encoder.encode_firings(raw).front().bytes);
  ldn::fuzz::append_record(seed, position);
  write_seed(dir, "VLP-16-position", seed.data(), seed.size());
}

ldn::core::RangeImage ouster_image(const os::SensorMetadata& m) {
  ldn::core::RangeImage img({m.pixels_per_column, m.columns_per_frame, m.returns()});
  for (std::uint32_t col = 0; col < m.columns_per_frame; ++col) {
    img.set_column(col, 1'000'000'000'000LL + static_cast<std::int64_t>(col) * 97'656);
  }
  for (std::size_t pixel = 0; pixel < img.geometry().pixels(); pixel += 3) {
    img.set_pixel(pixel, 5.0f + static_cast<float>(pixel % 50), 0, 0, 0, 40.0f,
                  ldn::core::ReturnType::kSingle, 0);
  }
  return img;
}

// The option byte's profile and window bits follow ouster_packet.cpp.
void ouster_seeds(const fs::path& dir) {
  constexpr const auto& kProfiles = ldn::test::ouster::kAllProfiles;
  for (std::uint8_t p = 0; p < kProfiles.size(); ++p) {
    for (const bool windowed : {false, true}) {
      const std::array<std::uint32_t, 2> window = windowed
                                                      ? std::array<std::uint32_t, 2>{512 - 40, 200}
                                                      : std::array<std::uint32_t, 2>{0, 0};
      const os::SensorMetadata m =
          ldn::test::ouster::synthetic_metadata(kProfiles[p], 512, 16, window);
      const os::Encoder encoder(m);
      const ldn::core::RangeImage img = ouster_image(m);
      Bytes seed{static_cast<std::uint8_t>(p | (windowed ? 0x10u : 0u))};
      for (std::uint32_t frame = 7; frame <= 8; ++frame) {
        Bytes packets;
        os::EncodeHeader header = encoder.default_header();
        header.frame_id = frame;
        if (!encoder.encode(img, header, packets)) throw std::runtime_error("ouster encode failed");
        const std::size_t keep = frame == 7 ? packets.size() : encoder.packet_size();
        for (std::size_t off = 0; off < keep; off += encoder.packet_size())
          ldn::fuzz::append_record(seed, {packets.data() + off, encoder.packet_size()});
      }
      write_seed(dir, std::string(os::profile_name(kProfiles[p])) + (windowed ? "-window" : ""),
                 seed.data(), seed.size());
    }
  }
}

Bytes read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void pcap_seeds(const fs::path& dir, const fs::path& scratch) {
  for (const std::uint32_t link :
       {io::kLinkTypeEthernet, io::kLinkTypeNull, io::kLinkTypeRaw, io::kLinkTypeLoop,
        io::kLinkTypeLinuxSll, io::kLinkTypeIpv4, io::kLinkTypeLinuxSll2}) {
    {
      io::PcapWriter writer(scratch, link);
      const Bytes small(1206, 0x5A);
      const Bytes fragmented(12608, 0xA5);  // an Ouster LEGACY packet: nine fragments
      writer.write(small, 1'000'000'000, 0xC0A801C9, 2368, 0xFFFFFFFF, 2368);
      writer.write(fragmented, 1'000'100'000, 0xC0A801C9, 7502, 0xC0A80164, 7502);
      writer.write(fragmented, 1'000'200'000, 0xC0A801C9, 7502, 0xC0A80164, 7502, 576);
      writer.write_raw(Bytes(30, 0x45), 1'000'300'000, 64);
    }
    const Bytes file = read_bytes(scratch);
    write_seed(dir, "link-" + std::to_string(link) + ".pcap", file.data(), file.size());
  }
  fs::remove(scratch);
}

void kitti_seeds(const fs::path& dir) {
  std::vector<float> points;
  Bytes labels;
  for (int i = 0; i < 48; ++i) {
    const float a = 0.13f * static_cast<float>(i);
    const bool padding = i % 16 == 15;
    for (float v :
         {padding ? -1.0f : 10.0f * std::cos(a), padding ? -1.0f : 10.0f * std::sin(a),
          padding ? -1.0f : -1.5f + 0.05f * static_cast<float>(i % 7), padding ? -1.0f : 0.3f})
      points.push_back(v);
    const std::uint32_t label = i % 5 == 0 ? 110u : 40u;
    for (int b = 0; b < 4; ++b) labels.push_back(static_cast<std::uint8_t>(label >> (8 * b)));
  }
  const auto* point_bytes = reinterpret_cast<const std::uint8_t*>(points.data());
  for (const std::uint8_t options : {0, 2, 3}) {
    Bytes seed{options};
    ldn::fuzz::append_record(seed, {point_bytes, points.size() * sizeof(float)});
    if ((options & 2u) != 0) seed.insert(seed.end(), labels.begin(), labels.end());
    write_seed(dir, "scan-" + std::to_string(options), seed.data(), seed.size());
  }
}

void safetensors_seeds(const fs::path& dir) {
  namespace nn = ldn::core::nn;
  std::map<std::string, nn::SafeTensor> tensors;
  tensors["conv.weight"] = {nn::DType::kF32, {2, 3}, {1, 2, 3, 4, 5, 6}, {}};
  tensors["conv.qweight"] = {nn::DType::kU8, {4}, {}, {1, 2, 3, 250}};
  const auto bytes = nn::write_safetensors(tensors, {{"format", "pt"}});
  write_seed(dir, "two-tensors.safetensors", bytes.data(), bytes.size());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_make_seeds OUT_DIR\n");
    return 2;
  }
  try {
    const fs::path out = argv[1];
    velodyne_seeds(out / "velodyne_packet");
    ouster_seeds(out / "ouster_packet");
    pcap_seeds(out / "pcap_reader", out / "scratch.pcap");
    kitti_seeds(out / "kitti_scan");
    safetensors_seeds(out / "safetensors");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz_make_seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
