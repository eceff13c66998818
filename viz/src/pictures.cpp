#include "ldn/viz/pictures.hpp"

#include <cstdio>

namespace ldn::viz {
namespace {

std::filesystem::path save(const Image& image, const std::filesystem::path& dir,
                           const std::string& stem, const char* view) {
  const auto path = dir / (stem + "_" + view + ".png");
  write_png(image, path);
  return path;
}

// Back-to-front order of the bird's-eye view: what a reader looks for is drawn last.
int draw_order(Outcome o) noexcept {
  switch (o) {
    case Outcome::kTrueNegative: return 0;
    case Outcome::kTruePositive: return 1;
    case Outcome::kFalsePositive: return 2;
    case Outcome::kFalseNegative: return 3;
    case Outcome::kNone: break;
  }
  return -1;
}

}  // namespace

std::vector<std::filesystem::path> write_frame_pictures(const core::RangeImage& frame,
                                                        std::span<const std::uint8_t> removed,
                                                        std::span<const float> snow_prob,
                                                        const std::filesystem::path& dir,
                                                        const std::string& stem,
                                                        const RenderOptions& options) {
  std::vector<std::filesystem::path> written;
  written.push_back(save(range_image(frame, options), dir, stem, "before"));
  written.push_back(save(range_image(frame, removed, snow_prob, options), dir, stem, "after"));
  written.push_back(save(bird_eye(frame, removed, snow_prob, options), dir, stem, "bev"));
  return written;
}

OutcomePixels write_scan_pictures(const core::dataset::ScoredScan& scan,
                                  const std::filesystem::path& dir, const std::string& stem,
                                  const RenderOptions& options,
                                  std::vector<std::filesystem::path>& written) {
  for (auto& path :
       write_frame_pictures(scan.image, scan.pixel_snow, scan.pixel_score, dir, stem, options))
    written.push_back(std::move(path));
  const auto outcome = [&](std::size_t point) {
    return outcome_of(scan.truth[point] != 0, scan.predicted[point] != 0);
  };
  OutcomePixels counts;
  std::vector<Outcome> pixels(scan.pixel_winner.size(), Outcome::kNone);
  for (std::size_t p = 0; p < pixels.size(); ++p) {
    if (scan.pixel_winner[p] < 0) continue;
    pixels[p] = outcome(static_cast<std::size_t>(scan.pixel_winner[p]));
    counts.tp += pixels[p] == Outcome::kTruePositive;
    counts.fp += pixels[p] == Outcome::kFalsePositive;
    counts.fn += pixels[p] == Outcome::kFalseNegative;
    counts.tn += pixels[p] == Outcome::kTrueNegative;
  }
  written.push_back(
      save(range_image_of_outcomes(scan.image.rows(), scan.image.cols(), pixels, options), dir,
           stem, "confusion"));
  std::vector<PlanPoint> plan;
  plan.reserve(scan.points.size());
  for (int layer = 0; layer <= 3; ++layer) {
    for (std::size_t i = 0; i < scan.points.size(); ++i) {
      const Outcome o = outcome(i);
      if (draw_order(o) == layer)
        plan.push_back({scan.points[i].x, scan.points[i].y, colour_of(o)});
    }
  }
  written.push_back(save(bird_eye(plan, options), dir, stem, "bev_confusion"));
  return counts;
}

std::string scan_stem(const std::string& sequence, std::uint32_t frame) {
  char number[16];
  std::snprintf(number, sizeof(number), "%06u", frame);
  return sequence + "_" + number;
}

}  // namespace ldn::viz
