#include "layout.hpp"

#include <algorithm>

namespace ldn::drivers::velodyne::detail {
namespace {

constexpr std::uint16_t kBankFlags[4] = {kFlagUpper, kFlagLower, kFlagBank2, kFlagBank3};

// HDL-64E firing offsets of the four lasers of a group (lidar-drivers.md 1.5).
constexpr float kS2Group[4] = {0.0f, 1.26f, 2.46f, 3.66f};
constexpr float kS3Group[4] = {0.0f, 1.3f, 2.5f, 3.7f};

}  // namespace

PacketLayout make_layout(Model model, ReturnMode mode, double cycle_us) noexcept {
  PacketLayout L;
  L.model = model;
  L.mode = mode;
  L.cycles = cycles_per_packet(model, mode);
  const double nominal_cycle = firing_cycle_us(model);
  L.cycle_us = cycle_us > 0.0 ? cycle_us : nominal_cycle;
  const double scale = L.cycle_us / nominal_cycle;
  L.packet_us = L.cycle_us * L.cycles;
  const bool dual = mode == ReturnMode::kDual;
  for (std::size_t b = 0; b < kBlocksPerPacket; ++b) {
    BlockLayout& bl = L.blocks[b];
    for (std::size_t c = 0; c < kChannelsPerBlock; ++c) {
      std::uint16_t laser = static_cast<std::uint16_t>(c);
      std::uint32_t cycle = 0;
      double t_in_cycle = 0.0;
      switch (model) {
        case Model::kVlp16:
        case Model::kVlp16HiRes: {
          // Two firing sequences per block, 16 lasers 2.304 µs apart in each.
          const std::size_t pair = dual ? b / 2 : b;
          laser = static_cast<std::uint16_t>(c % 16);
          cycle = static_cast<std::uint32_t>(2 * pair + c / 16);
          t_in_cycle = 2.304 * static_cast<double>(c % 16);
          bl.cycle = static_cast<std::uint8_t>(2 * pair);
          break;
        }
        case Model::kVlp32c: {
          cycle = static_cast<std::uint32_t>(dual ? b / 2 : b);
          t_in_cycle = 2.304 * static_cast<double>(c / 2);
          bl.cycle = static_cast<std::uint8_t>(cycle);
          break;
        }
        case Model::kHdl32e: {
          // [VD]'s table: 32 single firings 1.152 µs apart (not [RD]'s ch/2, copied from 32C).
          cycle = static_cast<std::uint32_t>(dual ? b / 2 : b);
          t_in_cycle = 1.152 * static_cast<double>(c);
          bl.cycle = static_cast<std::uint8_t>(cycle);
          break;
        }
        case Model::kHdl64eS2:
        case Model::kHdl64eS3: {
          // Upper and lower blocks alternate and fire together; dual repeats each pair.
          laser = static_cast<std::uint16_t>(c + 32 * (b % 2));
          cycle = static_cast<std::uint32_t>(dual ? b / 4 : b / 2);
          const bool s2 = model == Model::kHdl64eS2;
          t_in_cycle = (s2 ? 6.0 : 7.2) * static_cast<double>(c / 4) +
                       static_cast<double>(s2 ? kS2Group[c % 4] : kS3Group[c % 4]);
          bl.cycle = static_cast<std::uint8_t>(cycle);
          break;
        }
        case Model::kVls128: {
          // Single: 3 columns of 4 banks. Dual: 1 column, bank pairs (last, strongest), 8 blocks.
          const std::size_t bank = dual ? b / 2 : b % 4;
          laser = static_cast<std::uint16_t>(32 * bank + c);
          cycle = static_cast<std::uint32_t>(dual ? 0 : b / 4);
          // 8 lasers fire at once; 16 groups plus a maintenance slot after the 8th (20 slots
          // of 2.665 µs per 53.3 µs sequence).
          const std::uint32_t group = laser / 8u;
          t_in_cycle = 2.665 * static_cast<double>(group + group / 8);
          bl.cycle = static_cast<std::uint8_t>(cycle);
          break;
        }
      }
      L.laser[b][c] = laser;
      L.cycle[b][c] = static_cast<std::uint8_t>(cycle);
      const double t = L.cycle_us * cycle + t_in_cycle * scale;
      L.time_us[b][c] = static_cast<float>(t);
      L.time_ns[b][c] = std::llround(static_cast<double>(L.time_us[b][c]) * 1000.0);
      L.dt_us[b][c] = static_cast<float>(t - L.cycle_us * bl.cycle);
    }
    bl.used = true;
    switch (model) {
      case Model::kHdl64eS2:
      case Model::kHdl64eS3:
        bl.flag = (b % 2 == 0) ? kFlagUpper : kFlagLower;
        if (dual) {
          // Pattern 0,1,0,1,2,3,2,3,...: block i strongest, block i+2 last.
          const bool first_of_pair = (b / 2) % 2 == 0;
          bl.ret = first_of_pair ? 0 : 1;
          bl.partner = static_cast<std::int8_t>(first_of_pair ? b + 2 : b - 2);
        }
        break;
      case Model::kVls128:
        if (dual) {
          bl.used = b < 8;
          bl.flag = kBankFlags[(b / 2) % 4];
          bl.ret = (b % 2 == 0) ? 1 : 0;  // (last, strongest)
          bl.partner = static_cast<std::int8_t>(b % 2 == 0 ? b + 1 : b - 1);
          if (!bl.used) bl.partner = -1;
        } else {
          bl.flag = kBankFlags[b % 4];
        }
        break;
      default:
        bl.flag = kFlagUpper;
        if (dual) {
          // Block pairs share an azimuth: the first is the last echo, the second the strongest.
          bl.ret = (b % 2 == 0) ? 1 : 0;
          bl.partner = static_cast<std::int8_t>(b % 2 == 0 ? b + 1 : b - 1);
        }
        break;
    }
  }
  // Rate blocks: the first block and the last used block of a later cycle.
  L.rate_first = 0;
  L.rate_last = 0;
  for (std::size_t b = kBlocksPerPacket; b-- > 0;) {
    if (L.blocks[b].used && L.blocks[b].cycle != L.blocks[0].cycle) {
      L.rate_last = static_cast<std::uint8_t>(b);
      break;
    }
  }
  L.rate_dt_us = L.rate_last == 0 ? 0.0
                                  : L.cycle_us * (L.blocks[L.rate_last].cycle - L.blocks[0].cycle);
  return L;
}

std::uint32_t columns_for(double cycle_us, double rpm) noexcept {
  const double per_cycle = deg_per_us(rpm) * cycle_us;
  if (!(per_cycle > 0.0)) return 0;
  return static_cast<std::uint32_t>(std::max(1.0, std::round(360.0 / per_cycle)));
}

}  // namespace ldn::drivers::velodyne::detail
