#pragma once
// The fault table of the real captures (README, "Fault figures"), shared by the vendors' tests:
// each fault made from a clean capture (loss, reordering, duplicates, junk, truncation, another
// sender, a sensor restart), decoded, and checked against the clean decode: every column the
// fault did not touch is bit for bit the clean one, and the fault shows in exactly the counter
// that names it. A packet type only needs `time_ns` and a `bytes_of(packet)` overload that ADL
// finds (the payload, mutable).

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "common/packet_faults.hpp"
#include "common/udp_sender.hpp"
#include "ldn/core/range_image.hpp"
#include "ldn/drivers/decoder.hpp"
#include "ldn/drivers/io/udp_receiver.hpp"

namespace ldn::test {

/// What a decode of a (faulty) stream gave.
struct FaultDecode {
  std::vector<core::RangeImage> frames;
  drivers::DecoderStats stats;
};

/// The one counter a fault must show in.
enum class FaultCounter { kNone, kLost, kStale, kRejected, kRestart, kFilteredAtSocket };

template <class Packet>
struct Fault {
  std::string name;
  FaultCounter counter = FaultCounter::kNone;
  /// Removes returns (loss, truncation): columns next to the gap may then differ.
  bool removes_data = false;
  /// The faulty stream, and how many packets the fault removed, duplicated, added or filtered.
  std::function<std::vector<Packet>(const std::vector<Packet>&, std::size_t&)> make;
};

template <class Packet>
std::vector<Packet> dropped(const std::vector<Packet>& in, double share, std::size_t& n) {
  std::mt19937 rng(7);
  std::bernoulli_distribution drop(share);
  std::vector<Packet> out;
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
  // A short capture still loses one: the one in the middle.
  if (n == 0 && share > 0.0 && in.size() > 6) {
    out.erase(out.begin() + static_cast<std::ptrdiff_t>(in.size() / 2));
    ++n;
  }
  return out;
}

/// 5 % of the packets sent again, right after (delay 0) or `delay` packets later.
template <class Packet>
std::vector<Packet> duplicated(const std::vector<Packet>& in, std::size_t delay, std::size_t& n) {
  std::mt19937 rng(11);
  std::bernoulli_distribution dup(0.05);
  std::vector<Packet> out = in;
  for (std::size_t i = in.size(); i-- > 0;) {
    if (!dup(rng) || i + delay >= out.size()) continue;
    Packet copy = in[i];
    copy.time_ns = out[i + delay].time_ns;
    out.insert(out.begin() + static_cast<std::ptrdiff_t>(i + delay + 1), copy);
    ++n;
  }
  return out;
}

/// Random bytes of random sizes after every 20th packet (another device, a scanner on the
/// port); every other one has the size of a real packet, `packet_size`.
template <class Packet>
std::vector<Packet> with_junk(const std::vector<Packet>& in, std::size_t packet_size,
                              std::size_t& n) {
  std::mt19937 rng(13);
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_int_distribution<std::size_t> size(1, 1400);
  std::vector<Packet> out;
  for (std::size_t i = 0; i < in.size(); ++i) {
    out.push_back(in[i]);
    if (i % 20 != 10) continue;
    Packet junk{};
    auto& bytes = bytes_of(junk);
    bytes.resize(i % 40 == 10 ? packet_size : size(rng));
    for (auto& b : bytes) b = static_cast<std::uint8_t>(byte(rng));
    junk.time_ns = in[i].time_ns;
    out.push_back(std::move(junk));
    ++n;
  }
  return out;
}

/// Every 50th packet cut to half its size.
template <class Packet>
std::vector<Packet> truncated(const std::vector<Packet>& in, std::size_t& n) {
  std::vector<Packet> out = in;
  for (std::size_t i = 7; i < out.size(); i += 50) {
    bytes_of(out[i]).resize(bytes_of(out[i]).size() / 2);
    ++n;
  }
  return out;
}

/// Another sensor's stream on the port (`foreign`, one of its packets before each of ours):
/// packets as the decoder sees them when both go through the stream's socket.
template <class Packet>
std::vector<Packet> interleaved(const std::vector<Packet>& ours, const std::vector<Packet>& foreign,
                                std::size_t& n) {
  std::vector<Packet> out;
  for (std::size_t i = 0; i < ours.size(); ++i) {
    if (!foreign.empty()) {
      Packet other = foreign[i % foreign.size()];
      other.time_ns = ours[i].time_ns;
      out.push_back(std::move(other));
      ++n;
    }
    out.push_back(ours[i]);
  }
  return out;
}

/// The same two streams sent for real: ours from 127.0.0.1, the other sensor's from 127.0.0.2,
/// one of its packets before each of ours, into a UdpReceiver with `source_address` 127.0.0.1
/// (what `sensor.source_address` configures). Returns the packets that came through, with their
/// capture times, and counts in `n` the datagrams the receiver filtered out. Sent one pair at a
/// time, so the socket buffer never overflows. Empty when 127.0.0.2 cannot be bound here.
template <class Packet>
std::vector<Packet> through_source_filter(const std::vector<Packet>& ours,
                                          const std::vector<Packet>& foreign, std::size_t& n) {
  drivers::io::UdpReceiverConfig config;
  config.bind_address = "127.0.0.1";
  config.source_address = "127.0.0.1";
  config.rcvbuf_bytes = std::size_t{1} << 20;
  drivers::io::UdpReceiver receiver(config);
  const UdpSender sensor("127.0.0.1");
  const UdpSender other("127.0.0.2");
  std::vector<Packet> out;
  if (!sensor.bound() || !other.bound()) return out;
  drivers::io::UdpPacket got;
  for (std::size_t i = 0; i < ours.size(); ++i) {
    if (!foreign.empty()) {
      EXPECT_TRUE(other.send(bytes_of(foreign[i % foreign.size()]), receiver.port()));
    }
    EXPECT_TRUE(sensor.send(bytes_of(ours[i]), receiver.port()));
    if (!receiver.receive(got, std::chrono::milliseconds(2000))) {
      ADD_FAILURE() << "packet " << i << " never arrived";
      break;
    }
    Packet p = ours[i];
    bytes_of(p).assign(got.payload.begin(), got.payload.end());
    out.push_back(std::move(p));
  }
  n = receiver.stats().filtered_out;
  EXPECT_EQ(receiver.stats().kernel_drops, 0u);
  return out;
}

/// The faults every vendor's capture gets. `packet_size`: the size of the stream's packets
/// (junk of that size must be caught by content); `restarted`: the stream again after 2 s of
/// silence as the vendor's sensor sends it after a power cycle; `foreign`: another sensor's
/// stream of the same kind.
template <class Packet>
std::vector<Fault<Packet>> common_faults(
    std::size_t packet_size,
    std::function<std::vector<Packet>(const std::vector<Packet>&)> restarted,
    std::function<std::vector<Packet>(const std::vector<Packet>&)> foreign) {
  using F = Fault<Packet>;
  using Stream = std::vector<Packet>;
  return {
      F{"1 % loss", FaultCounter::kLost, true,
        [](const Stream& p, std::size_t& n) { return dropped(p, 0.01, n); }},
      F{"10 % loss", FaultCounter::kLost, true,
        [](const Stream& p, std::size_t& n) { return dropped(p, 0.10, n); }},
      F{"reordered within 8", FaultCounter::kNone, false,
        [](const Stream& p, std::size_t&) {
          return rearranged(p, reordered_within(p.size(), 8, 3));
        }},
      F{"5 % duplicates, adjacent", FaultCounter::kStale, false,
        [](const Stream& p, std::size_t& n) { return duplicated(p, 0, n); }},
      F{"5 % duplicates, 6 later", FaultCounter::kStale, false,
        [](const Stream& p, std::size_t& n) { return duplicated(p, 6, n); }},
      F{"junk on the port", FaultCounter::kRejected, false,
        [packet_size](const Stream& p, std::size_t& n) { return with_junk(p, packet_size, n); }},
      F{"truncated packets (1 in 50)", FaultCounter::kRejected, true,
        [](const Stream& p, std::size_t& n) { return truncated(p, n); }},
      F{"another sensor on the port, `source_address` set", FaultCounter::kFilteredAtSocket, false,
        [foreign](const Stream& p, std::size_t& n) {
          return through_source_filter(p, foreign(p), n);
        }},
      F{"restart after 2 s silence", FaultCounter::kRestart, false,
        [restarted](const Stream& p, std::size_t&) { return restarted(p); }},
  };
}

/// Columns valid in both frames, and how many of them differ in any pixel or in time.
struct ColumnMatch {
  std::size_t shared = 0, differing = 0;
  /// Farthest a differing column lies from a column that lost returns (columns, wrapping).
  std::size_t max_distance = 0;
};

inline ColumnMatch compare_columns(const core::RangeImage& clean, const core::RangeImage& got) {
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
    // where a packet boundary falls inside it, and a destaggered column from several): only
    // the others must match.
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

inline std::size_t points_of(const std::vector<core::RangeImage>& frames) {
  std::size_t n = 0;
  for (const auto& f : frames) n += f.count_valid();
  return n;
}

/// The markdown table, one row per capture and fault.
class FaultTable {
 public:
  FaultTable()
      : markdown_(
            "| capture | fault | packets affected | frames (complete) | points | lost | rejected | "
            "stale | decoded | restarts | untouched columns identical | differing (farthest "
            "from a gap) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n") {}

  /// The clean decode's row, then one row per fault, each checked. `max_gap_distance`: how far
  /// from a gap a column may differ when packets are missing (the decoder interpolates towards
  /// the missing packet).
  template <class Packet>
  void add_capture(const std::string& capture, const std::vector<Packet>& packets,
                   const FaultDecode& clean,
                   const std::function<FaultDecode(const std::vector<Packet>&)>& decode,
                   const std::vector<Fault<Packet>>& faults, std::size_t max_gap_distance) {
    const auto& c0 = clean.stats;
    row(capture, "none", 0, clean, "—", "—");
    for (const Fault<Packet>& fault : faults) {
      SCOPED_TRACE(capture + ": " + fault.name);
      std::size_t affected = 0;
      const auto faulty = fault.make(packets, affected);
      if (fault.counter == FaultCounter::kFilteredAtSocket && faulty.empty()) {
        notes_ += "- " + capture + ": " + fault.name + " not run (127.0.0.2 cannot be bound)\n";
        continue;
      }
      const FaultDecode got = decode(faulty);
      const auto& s = got.stats;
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
      if (fault.removes_data) {
        EXPECT_LE(max_distance, max_gap_distance) << differing << " of " << shared << " differ";
      } else {
        EXPECT_EQ(differing, 0u) << "of " << shared << " shared columns";
      }
      // Each fault in its own counter, and in no other.
      const auto grew = [](std::uint64_t now, std::uint64_t before) { return now - before; };
      const std::uint64_t lost = grew(s.packets_lost, c0.packets_lost);
      const std::uint64_t stale = grew(s.packets_stale, c0.packets_stale);
      const std::uint64_t rejected = grew(s.packets_rejected, c0.packets_rejected);
      EXPECT_EQ(lost, fault.counter == FaultCounter::kLost ? affected : 0u) << "lost";
      EXPECT_EQ(stale, fault.counter == FaultCounter::kStale ? affected : 0u) << "stale";
      EXPECT_EQ(rejected, fault.counter == FaultCounter::kRejected ? affected : 0u) << "rejected";
      EXPECT_EQ(s.stream_restarts, fault.counter == FaultCounter::kRestart ? 1u : 0u);
      if (fault.counter == FaultCounter::kRestart) {
        EXPECT_TRUE(twice);
      }
      if (fault.counter == FaultCounter::kFilteredAtSocket) {
        EXPECT_EQ(affected, packets.size()) << "one foreign datagram filtered per packet";
      }
      if (!fault.removes_data) {
        EXPECT_EQ(got.frames.size(), clean.frames.size() * (twice ? 2 : 1));
      }
      row(capture, fault.name, affected, got,
          std::to_string(shared - differing) + " of " + std::to_string(shared),
          std::to_string(differing) + " (" + std::to_string(max_distance) + ")");
      ++rows_checked_;
    }
  }

  [[nodiscard]] std::string markdown() const { return markdown_ + notes_; }
  [[nodiscard]] std::size_t rows_checked() const { return rows_checked_; }

 private:
  void row(const std::string& capture, const std::string& fault, std::size_t affected,
           const FaultDecode& d, const std::string& identical, const std::string& differing) {
    const auto& s = d.stats;
    markdown_ += "| " + capture + " | " + fault + " | " + std::to_string(affected) + " | " +
                 std::to_string(d.frames.size()) + " (" + std::to_string(s.frames_complete) +
                 ") | " + std::to_string(points_of(d.frames)) + " | " +
                 std::to_string(s.packets_lost) + " | " + std::to_string(s.packets_rejected) +
                 " | " + std::to_string(s.packets_stale) + " | " +
                 std::to_string(s.packets_decoded) + " | " + std::to_string(s.stream_restarts) +
                 " | " + identical + " | " + differing + " |\n";
  }

  std::string markdown_;
  std::string notes_;
  std::size_t rows_checked_ = 0;
};

}  // namespace ldn::test
