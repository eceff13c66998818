// The label sidecar of simulated captures: round trip and every malformed-file error.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "ldn/core/dataset/label_sidecar.hpp"

namespace ds = ldn::core::dataset;

namespace {

std::filesystem::path temp_file(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("ldn_sidecar_" + name);
}

void expect_read_error(const std::filesystem::path& path, const std::string& fragment) {
  try {
    (void)ds::read_label_sidecar(path);
    FAIL() << "read " << path;
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path.string()), std::string::npos) << what;
    EXPECT_NE(what.find(fragment), std::string::npos) << what;
  }
}

}  // namespace

TEST(DatasetLabelSidecar, RoundTrip) {
  ds::LabelSidecar s{2, 3, {{0, 1, 2, 1, 1, 0}, {2, 2, 0, 0, 1, 1}}};
  const auto path = temp_file("roundtrip.labels");
  ds::write_label_sidecar(path, s);
  EXPECT_EQ(std::filesystem::file_size(path), 24u + 12u);
  const ds::LabelSidecar back = ds::read_label_sidecar(path);
  EXPECT_EQ(back.rows, 2u);
  EXPECT_EQ(back.cols, 3u);
  EXPECT_EQ(back.frames, s.frames);
}

TEST(DatasetLabelSidecar, MalformedFilesAreNamedErrors) {
  expect_read_error(temp_file("missing.labels"), "cannot open");
  const auto path = temp_file("bad.labels");
  { std::ofstream(path, std::ios::binary) << "NOTLABELS and more bytes than a header"; }
  expect_read_error(path, "LDNLABEL");
  ds::write_label_sidecar(path, {1, 2, {{1, 2}}});
  std::filesystem::resize_file(path, 25);
  expect_read_error(path, "label bytes");
  ds::write_label_sidecar(path, {1, 2, {{1, 2}}});
  {
    std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(25);
    f.put(7);
  }
  expect_read_error(path, "other than 0, 1, 2");
  EXPECT_THROW(ds::write_label_sidecar(path, {2, 2, {{1, 2}}}), std::invalid_argument);
  EXPECT_THROW(ds::write_label_sidecar(path, {1, 2, {{1, 3}}}), std::invalid_argument);
}

TEST(DatasetLabelSidecar, DualReturnSidecarsCarryBothLayers) {
  // Layer 0 then layer 1 of each frame, as core::RangeImage indexes them.
  ds::LabelSidecar s{1, 2, {{1, 2, 0, 2}, {0, 0, 1, 1}}, 2};
  const auto path = temp_file("dual.labels");
  ds::write_label_sidecar(path, s);
  EXPECT_EQ(std::filesystem::file_size(path), 28u + 8u);  // version 2 header: + u32 layers
  const ds::LabelSidecar back = ds::read_label_sidecar(path);
  EXPECT_EQ(back.layers, 2u);
  EXPECT_EQ(back.frames, s.frames);
  // One-layer sidecars stay version 1, byte for byte.
  ds::write_label_sidecar(path, {1, 2, {{1, 2}}});
  EXPECT_EQ(std::filesystem::file_size(path), 24u + 2u);
  EXPECT_EQ(ds::read_label_sidecar(path).layers, 1u);
  // Wrong layer counts, both ways.
  EXPECT_THROW(ds::write_label_sidecar(path, {1, 2, {{1, 2}}, 2}), std::invalid_argument);
  EXPECT_THROW(ds::write_label_sidecar(path, {1, 2, {{1, 2, 1, 1, 1, 1}}, 3}),
               std::invalid_argument);
  ds::write_label_sidecar(path, s);
  {
    std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(24);
    f.put(3);  // layers = 3
  }
  expect_read_error(path, "3 layers");
  ds::write_label_sidecar(path, s);
  std::filesystem::resize_file(path, 26);
  expect_read_error(path, "header cut short");
  ds::write_label_sidecar(path, s);
  std::filesystem::resize_file(path, 35);
  expect_read_error(path, "label bytes");
}
