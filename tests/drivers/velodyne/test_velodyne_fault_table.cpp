// Fault figures on the real Velodyne captures (skipped when the shared data is absent): packet
// loss, reordering, duplicates, junk on the port, truncated packets and a sensor restart, each
// made from the clean capture. For every fault: the frames and points released, the decoder's
// counters, and whether every column the fault did not touch (valid in both decodes) is bit for
// bit the clean decode's. LDN_FAULT_TABLE=<file> writes the figures as a markdown table (README,
// "Fault figures").

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <functional>
#include <random>
#include <string>

#include "common/packet_faults.hpp"
#include "common/test_data.hpp"
#include "velodyne_test_util.hpp"

namespace ldn::test::velodyne {
namespace {

namespace vd = drivers::velodyne;

struct Fault {
  const char* name;
  /// The faulty stream, and how many packets the fault removed, duplicated or added.
  std::function<std::vector<CapturedPacket>(const std::vector<CapturedPacket>&, std::size_t&)> make;
};

std::vector<CapturedPacket> dropped(const std::vector<CapturedPacket>& in, double share,
                                    std::size_t& n) {
  std::mt19937 rng(7);
  std::bernoulli_distribution drop(share);
  std::vector<CapturedPacket> out;
  bool dropped_last = false;
  for (std::size_t i = 0; i < in.size(); ++i) {
    // Never the first or last packets (no decoder can tell those are missing), never two in a
    // row: each loss is one gap the decoder sizes from the timestamps.
    const bool inside = i > 2 && i + 2 < in.size();
    dropped_last = inside && !dropped_last && drop(rng);
    if (dropped_last) {
      ++n;
      continue;
    }
    out.push_back(in[i]);
  }
  return out;
}

std::vector<CapturedPacket> duplicated(const std::vector<CapturedPacket>& in, std::size_t delay,
                                       std::size_t& n) {
  std::mt19937 rng(11);
  std::bernoulli_distribution dup(0.05);
  std::vector<CapturedPacket> out = in;
  for (std::size_t i = in.size(); i-- > 0;) {
    if (!dup(rng) || i + delay >= out.size()) continue;
    CapturedPacket copy = in[i];
    copy.time_ns = out[i + delay].time_ns;
    out.insert(out.begin() + static_cast<std::ptrdiff_t>(i + delay + 1), copy);
    ++n;
  }
  return out;
}

/// Random bytes of random sizes between the packets (another device, a scanner on the port).
std::vector<CapturedPacket> with_junk(const std::vector<CapturedPacket>& in, std::size_t& n) {
  std::mt19937 rng(13);
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_int_distribution<std::size_t> size(1, 1400);
  std::vector<CapturedPacket> out;
  for (std::size_t i = 0; i < in.size(); ++i) {
    out.push_back(in[i]);
    if (i % 20 != 10) continue;
    CapturedPacket junk;
    junk.bytes.resize(i % 40 == 10 ? vd::kDataPacketSize : size(rng));
    for (auto& b : junk.bytes) b = static_cast<std::uint8_t>(byte(rng));
    junk.time_ns = in[i].time_ns;
    out.push_back(std::move(junk));
    ++n;
  }
  return out;
}

std::vector<CapturedPacket> truncated(const std::vector<CapturedPacket>& in, std::size_t& n) {
  std::vector<CapturedPacket> out = in;
  for (std::size_t i = 7; i < out.size(); i += 50) {
    out[i].bytes.resize(out[i].bytes.size() / 2);
    ++n;
  }
  return out;
}

std::vector<Fault> faults() {
  return {
      {"1 % loss", [](const auto& p, std::size_t& n) { return dropped(p, 0.01, n); }},
      {"10 % loss", [](const auto& p, std::size_t& n) { return dropped(p, 0.10, n); }},
      {"reordered within 8",
       [](const auto& p, std::size_t&) { return rearranged(p, reordered_within(p.size(), 8, 3)); }},
      {"5 % duplicates, adjacent",
       [](const auto& p, std::size_t& n) { return duplicated(p, 0, n); }},
      {"5 % duplicates, 6 later",
       [](const auto& p, std::size_t& n) { return duplicated(p, 6, n); }},
      {"junk on the port", [](const auto& p, std::size_t& n) { return with_junk(p, n); }},
      {"truncated packets (1 in 50)",
       [](const auto& p, std::size_t& n) { return truncated(p, n); }},
      {"restart after 2 s silence",
       [](const auto& p, std::size_t&) { return fed_twice(p, 2'000'000'000); }},
  };
}

/// Columns valid in both frames, and how many of them differ in any pixel or in time.
struct ColumnMatch {
  std::size_t shared = 0, differing = 0;
  /// Farthest a differing column lies from a column that lost returns (columns, wrapping).
  std::size_t max_distance = 0;
};

ColumnMatch compare_columns(const core::RangeImage& clean, const core::RangeImage& got) {
  ColumnMatch m;
  if (clean.geometry() != got.geometry()) return m;
  const auto g = clean.geometry();
  std::vector<std::uint32_t> touched_cols, differing_cols;
  for (std::uint32_t c = 0; c < g.cols; ++c) {
    if (!clean.column_valid[c] || !got.column_valid[c]) {
      if (clean.column_valid[c]) touched_cols.push_back(c);
      continue;
    }
    // A column the fault touched has lost returns (a column gets firings from two packets
    // where a packet boundary falls inside it): only the others must match.
    bool touched = false;
    for (std::uint32_t l = 0; l < g.layers; ++l)
      for (std::uint32_t r = 0; r < g.rows; ++r) {
        const std::size_t p = clean.index(l, r, c);
        touched = touched || ((clean.range_m[p] > 0.0f) != (got.range_m[p] > 0.0f));
      }
    if (touched) {
      touched_cols.push_back(c);
      continue;
    }
    ++m.shared;
    bool same = clean.column_time_ns[c] == got.column_time_ns[c];
    for (std::uint32_t l = 0; l < g.layers; ++l) {
      for (std::uint32_t r = 0; r < g.rows; ++r) {
        const std::size_t p = clean.index(l, r, c);
        same = same && clean.range_m[p] == got.range_m[p] && clean.x_m[p] == got.x_m[p] &&
               clean.y_m[p] == got.y_m[p] && clean.z_m[p] == got.z_m[p] &&
               clean.intensity[p] == got.intensity[p] && clean.return_type[p] == got.return_type[p];
        // Offsets are relative to each frame's first firing: compare absolute firing times.
        if (clean.range_m[p] > 0.0f)
          same = same && clean.info.start_time_ns + clean.time_offset_ns[p] ==
                             got.info.start_time_ns + got.time_offset_ns[p];
      }
    }
    if (!same) differing_cols.push_back(c);
  }
  m.differing = differing_cols.size();
  for (const std::uint32_t d : differing_cols) {
    std::size_t nearest = g.cols;
    for (const std::uint32_t t : touched_cols) {
      const std::size_t gap = d > t ? d - t : t - d;
      nearest = std::min(nearest, std::min<std::size_t>(gap, g.cols - gap));
    }
    m.max_distance = std::max(m.max_distance, nearest);
  }
  return m;
}

std::size_t points_of(const std::vector<core::RangeImage>& frames) {
  std::size_t n = 0;
  for (const auto& f : frames) n += f.count_valid();
  return n;
}

struct Capture {
  const char* file;
  const char* name;
};

TEST(VelodyneFaultTable, UntouchedColumnsAreBitIdenticalAndCountersTellTheFault) {
  const Capture captures[] = {
      {"velodyne/mrpt/sample_velodyne_vlp16_gps.pcap", "VLP-16"},
      {"velodyne/veloview/monterey-first-100-packets.pcap", "HDL-32E"},
      {"velodyne/nebula/vls128/1614315746471294674.pcap", "VLS-128"},
  };
  std::string table =
      "| capture | fault | packets affected | frames (complete) | points | lost | rejected | "
      "stale | decoded | restarts | untouched columns identical | differing (farthest from a gap) |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  std::size_t checked = 0;
  for (const Capture& cap : captures) {
    const auto path = shared_data(cap.file);
    if (!std::filesystem::exists(path)) continue;
    // The lidar packets only (position packets on 8308 are another stream), so that each fault
    // is counted by one counter.
    std::vector<CapturedPacket> packets;
    for (auto& p : read_capture(path))
      if (p.bytes.size() == vd::kDataPacketSize) packets.push_back(std::move(p));
    const auto clean = decode_capture(packets, vd::DecoderConfig{});
    ASSERT_NE(clean.decoder, nullptr);
    vd::DecoderConfig grid;  // the clean stream's grid (see VelodyneFaults)
    grid.rpm = clean.decoder->sensor().rpm;
    grid.firing_cycle_us = clean.decoder->firing_cycle_us();
    const auto& c0 = clean.decoder->stats();
    table += std::string("| ") + cap.name + " | none | 0 | " + std::to_string(clean.frames.size()) +
             " (" + std::to_string(c0.frames_complete) + ") | " +
             std::to_string(points_of(clean.frames)) + " | " + std::to_string(c0.packets_lost) +
             " | " + std::to_string(c0.packets_rejected) + " | " +
             std::to_string(c0.packets_stale) + " | " + std::to_string(c0.packets_decoded) + " | " +
             std::to_string(c0.stream_restarts) + " | — | — |\n";
    for (const Fault& fault : faults()) {
      SCOPED_TRACE(std::string(cap.name) + ": " + fault.name);
      std::size_t affected = 0;
      const auto faulty = fault.make(packets, affected);
      const auto got = decode_capture(faulty, grid);
      ASSERT_NE(got.decoder, nullptr);
      const auto& s = got.decoder->stats();
      const bool twice = got.frames.size() == 2 * clean.frames.size() && s.stream_restarts == 1;
      std::size_t shared = 0, differing = 0, max_distance = 0;
      for (std::size_t k = 0; k < got.frames.size(); ++k) {
        const std::size_t ref = twice ? k % clean.frames.size() : k;
        if (ref >= clean.frames.size()) break;
        const ColumnMatch m = compare_columns(clean.frames[ref], got.frames[k]);
        shared += m.shared;
        differing += m.differing;
        max_distance = std::max(max_distance, m.max_distance);
      }
      EXPECT_GT(shared, 0u);
      const std::string name = fault.name;
      const bool removes_data = name.find("loss") != std::string::npos ||
                                name.find("truncated") == 0;
      if (removes_data) {
        // A missing packet also moves the azimuths of the block before it (the decoder
        // interpolates a block's azimuth towards the next packet's): only columns next to the
        // gap may differ.
        EXPECT_LE(max_distance, 2u) << differing << " of " << shared << " columns differ";
      } else {
        EXPECT_EQ(differing, 0u) << "of " << shared << " shared columns";
      }
      if (name.find("loss") != std::string::npos) {
        EXPECT_EQ(s.packets_lost - c0.packets_lost, affected);
      } else if (name.find("duplicates") != std::string::npos) {
        EXPECT_EQ(s.packets_stale - c0.packets_stale, affected);
      } else if (name.find("junk") != std::string::npos || name.find("truncated") == 0) {
        EXPECT_EQ(s.packets_rejected - c0.packets_rejected, affected);
      } else if (name.find("restart") == 0) {
        EXPECT_EQ(s.stream_restarts, 1u);
        EXPECT_TRUE(twice);
      } else {
        EXPECT_EQ(got.frames.size(), clean.frames.size());
        EXPECT_EQ(s.packets_stale, c0.packets_stale);
      }
      table += std::string("| ") + cap.name + " | " + fault.name + " | " +
               std::to_string(affected) + " | " + std::to_string(got.frames.size()) + " (" +
               std::to_string(s.frames_complete) + ") | " + std::to_string(points_of(got.frames)) +
               " | " + std::to_string(s.packets_lost) + " | " + std::to_string(s.packets_rejected) +
               " | " + std::to_string(s.packets_stale) + " | " + std::to_string(s.packets_decoded) +
               " | " + std::to_string(s.stream_restarts) + " | " +
               std::to_string(shared - differing) + " of " + std::to_string(shared) + " | " +
               std::to_string(differing) + " (" + std::to_string(max_distance) + ") |\n";
      ++checked;
    }
  }
  std::printf("%s", table.c_str());
  if (const char* out = std::getenv("LDN_FAULT_TABLE")) std::ofstream(out) << table;
  if (checked == 0) GTEST_SKIP() << "shared data not found (tests read ../shared/data in place)";
}

}  // namespace
}  // namespace ldn::test::velodyne
