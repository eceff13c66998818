#pragma once
/// @file pictures.hpp
/// @brief The picture sets `lidar-denoise render` and `eval --render` write, one PNG per view.

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "ldn/core/dataset/evaluation.hpp"
#include "ldn/core/range_image.hpp"
#include "ldn/viz/render.hpp"

namespace ldn::viz {

/// Pixels of each colour in a confusion picture (one per range-image pixel that has a point).
struct OutcomePixels {
  std::uint64_t tp = 0, fp = 0, fn = 0, tn = 0;
};

/// A frame and what a filter removed from it (per pixel, every layer): <stem>_before.png and
/// <stem>_after.png (range image, layer 0), <stem>_bev.png (every layer). `removed` and
/// `snow_prob` as in range_image(). Returns the files written, in that order.
/// @throw std::runtime_error naming the file that could not be written.
std::vector<std::filesystem::path> write_frame_pictures(const core::RangeImage& frame,
                                                        std::span<const std::uint8_t> removed,
                                                        std::span<const float> snow_prob,
                                                        const std::filesystem::path& dir,
                                                        const std::string& stem,
                                                        const RenderOptions& options);

/// The frame pictures of a scored scan (its projection, the filter's pixel decisions and
/// scores), plus <stem>_confusion.png, each pixel in the colour of the outcome of the point
/// the filter saw there (the same points as eval's single and nearest returns), and
/// <stem>_bev_confusion.png with every scored point (true negatives first, then true
/// positives, false positives and false negatives over them). Appends the files to `written`.
OutcomePixels write_scan_pictures(const core::dataset::ScoredScan& scan,
                                  const std::filesystem::path& dir, const std::string& stem,
                                  const RenderOptions& options,
                                  std::vector<std::filesystem::path>& written);

/// "<sequence>_<frame, 6 digits>", e.g. "22_000031": the stem eval --render gives a scan.
[[nodiscard]] std::string scan_stem(const std::string& sequence, std::uint32_t frame);

}  // namespace ldn::viz
