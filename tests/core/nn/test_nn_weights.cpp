// NnWeights: the safetensors reader and the weight validation must refuse every malformed or
// mismatched file with a message naming the problem, and never read out of bounds.

#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <stdexcept>
#include <string>

#include "ldn/core/nn/safetensors.hpp"
#include "ldn/core/nn/sha256.hpp"
#include "ldn/core/nn/weights.hpp"
#include "test_nn_common.hpp"

namespace nn = ldn::core::nn;

namespace {

std::span<const std::byte> as_bytes(const std::string& s) {
  return {reinterpret_cast<const std::byte*>(s.data()), s.size()};
}

std::vector<std::byte> with_header(const std::string& json, std::size_t data_bytes = 0) {
  std::vector<std::byte> out(8 + json.size() + data_bytes);
  const std::uint64_t n = json.size();
  for (int i = 0; i < 8; ++i) out[i] = static_cast<std::byte>((n >> (8 * i)) & 0xff);
  std::memcpy(out.data() + 8, json.data(), json.size());
  return out;
}

std::string error_of(const std::vector<std::byte>& bytes) {
  try {
    (void)nn::Weights::from_file(nn::parse_safetensors(bytes, "test.safetensors"),
                                 "test.safetensors");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

const std::vector<std::byte>& valid_file() {
  static const std::vector<std::byte> bytes = nn::Weights::random(7).to_safetensors();
  return bytes;
}

std::uint64_t header_length(const std::vector<std::byte>& b) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | std::to_integer<std::uint64_t>(b[i]);
  return v;
}

// Rewrites one tensor or metadata entry of a valid file through the writer (checksum fixed up
// unless `keep_checksum`).
std::vector<std::byte> edited(const std::function<void(nn::SafeTensorsFile&)>& edit,
                              bool fix_checksum = true,
                              const std::vector<std::byte>& original = valid_file()) {
  auto file = nn::parse_safetensors(original);
  edit(file);
  auto bytes = nn::write_safetensors(std::map<std::string, nn::SafeTensor>(file.tensors.begin(),
                                                                           file.tensors.end()),
                                     file.metadata);
  if (fix_checksum) {
    auto reparsed = nn::parse_safetensors(bytes);
    file.metadata["checksum"] = nn::sha256_hex(reparsed.data_section);
    bytes = nn::write_safetensors(std::map<std::string, nn::SafeTensor>(file.tensors.begin(),
                                                                        file.tensors.end()),
                                  file.metadata);
  }
  return bytes;
}

}  // namespace

TEST(NnWeights, Sha256MatchesKnownVectors) {
  EXPECT_EQ(nn::sha256_hex(as_bytes("")),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(nn::sha256_hex(as_bytes("abc")),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(nn::sha256_hex(as_bytes("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(nn::sha256_hex(as_bytes(std::string(1000, 'a'))),
            "41edece42d63e8d9bf515a9ba6932e1c20cbc9f5a5d134645adb5db1b9737ea3");
}

TEST(NnWeights, NetworkHasTheDocumentedParameterCount) {
  std::size_t total = 0;
  for (const auto& p : nn::network_parameters()) {
    std::size_t n = 1;
    for (auto d : p.shape) n *= static_cast<std::size_t>(d);
    total += n;
  }
  EXPECT_EQ(nn::network_parameters().size(), 78u);
  EXPECT_EQ(total, 570180u);
}

TEST(NnWeights, RandomWeightsRoundTripThroughSafetensors) {
  const auto w = nn::Weights::random(3);
  const auto bytes = w.to_safetensors();
  const auto back = nn::Weights::from_file(nn::parse_safetensors(bytes), "roundtrip");
  for (const auto& p : nn::network_parameters()) {
    const auto a = w.tensor(p.name), b = back.tensor(p.name);
    ASSERT_EQ(a.size(), b.size()) << p.name;
    EXPECT_TRUE(std::equal(a.begin(), a.end(), b.begin())) << p.name;
  }
  EXPECT_EQ(back.metadata().at("architecture"), "4DenoiseNet");
}

TEST(NnWeights, LoadsTheGoldenRandomWeights) {
  const auto path = ldn::test::nn_golden("random_weights.safetensors");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "golden weights absent: " << path;
  const auto w = nn::load_weights(path);
  EXPECT_EQ(w.temporal_knn_key(), nn::TemporalKnnKey::kRange);
  EXPECT_FLOAT_EQ(w.normalisation().mean[0], 12.12f);
  EXPECT_FLOAT_EQ(w.normalisation().std[3], 0.86f);
  EXPECT_EQ(w.tensor("resBlock7.conv3.weight").size(), 128u * 128u * 9u);
}

TEST(NnWeights, MissingFileNamesThePath) {
  try {
    (void)nn::load_weights("/nonexistent/model.safetensors");
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/model.safetensors"), std::string::npos);
  }
}

TEST(NnWeights, RejectsTruncatedFiles) {
  const auto& full = valid_file();
  const std::size_t header_end = 8 + header_length(full);
  for (std::size_t cut :
       {std::size_t{0}, std::size_t{3}, std::size_t{8}, std::size_t{9}, header_end / 2,
        header_end - 1, header_end, header_end + 5, full.size() - 4, full.size() - 1}) {
    std::vector<std::byte> part(full.begin(), full.begin() + static_cast<std::ptrdiff_t>(cut));
    EXPECT_THROW((void)nn::Weights::from_file(nn::parse_safetensors(part, "cut"), "cut"),
                 std::runtime_error)
        << "cut at " << cut;
  }
}

TEST(NnWeights, RejectsLyingHeaderLengths) {
  auto bytes = valid_file();
  for (std::uint64_t lie :
       {std::uint64_t{0}, std::uint64_t{1}, std::uint64_t{bytes.size()},
        std::uint64_t{bytes.size() - 7}, std::uint64_t{1} << 40, ~std::uint64_t{0}}) {
    for (int i = 0; i < 8; ++i) bytes[i] = static_cast<std::byte>((lie >> (8 * i)) & 0xff);
    EXPECT_THROW((void)nn::parse_safetensors(bytes, "lie"), std::runtime_error) << lie;
  }
}

TEST(NnWeights, RejectsGarbageJsonAndBadEntries) {
  const char* bad[] = {
      "{not json",
      "[1, 2, 3]",
      R"({"a": 5})",
      R"({"a": {"dtype": "F64", "shape": [1], "data_offsets": [0, 8]}})",
      R"({"a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 4]}})",
      R"({"a": {"dtype": "F32", "shape": [1], "data_offsets": [0, 400]}})",
      R"({"a": {"dtype": "F32", "shape": [-1], "data_offsets": [0, 4]}})",
      R"({"a": {"dtype": "F32", "shape": [1], "data_offsets": [8, 4]}})",
      R"({"a": {"dtype": "F32", "shape": [1]}})",
      R"({"a": {"dtype": "F32", "shape": [4294967295, 4294967295], "data_offsets": [0, 4]}})",
      R"({"a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]}, "b": {"dtype": "F32", "shape": [1], "data_offsets": [4, 8]}})",
      R"({"__metadata__": {"k": 5}})",
      R"({"__metadata__": []})",
  };
  for (const char* json : bad) {
    EXPECT_THROW((void)nn::parse_safetensors(with_header(json, 16), "garbage"), std::runtime_error)
        << json;
  }
}

TEST(NnWeights, ParsesAMinimalValidFile) {
  auto bytes = with_header(
      R"({"a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]}, "i": {"dtype": "U8", "shape": [3], "data_offsets": [8, 11]}})",
      11);
  const float v[2] = {1.5f, -2.0f};
  std::memcpy(bytes.data() + bytes.size() - 11, v, 8);
  bytes[bytes.size() - 1] = std::byte{7};
  const auto f = nn::parse_safetensors(bytes);
  ASSERT_EQ(f.tensors.at("a").data.size(), 2u);
  EXPECT_EQ(f.tensors.at("a").data[1], -2.0f);
  EXPECT_EQ(f.tensors.at("i").bytes[2], 7);
}

TEST(NnWeights, BitFlipsAreRejectedOrHarmless) {
  const auto& good = valid_file();
  const std::size_t header_end = 8 + header_length(good);
  std::mt19937 rng(42);
  std::uniform_int_distribution<std::size_t> pos(0, good.size() - 1);
  int rejected = 0;
  for (int i = 0; i < 120; ++i) {
    auto bytes = good;
    // Half the flips inside the header, where the parser does most of its work.
    const std::size_t at = i % 2 == 0 ? pos(rng) % header_end : pos(rng);
    bytes[at] ^= static_cast<std::byte>(1u << (i % 8));
    const std::string err = error_of(bytes);
    if (!err.empty()) {
      ++rejected;
    } else {
      // Accepted: the flip can only have hit JSON whitespace or meaning-free padding.
      EXPECT_LT(at, header_end) << "a flipped data byte was accepted (checksum)";
    }
  }
  EXPECT_GT(rejected, 80);
}

TEST(NnWeights, RandomGarbageNeverCrashes) {
  std::mt19937 rng(1);
  for (int i = 0; i < 400; ++i) {
    std::vector<std::byte> bytes(rng() % 200);
    for (auto& b : bytes) b = static_cast<std::byte>(rng());
    if (bytes.size() >= 8 && i % 2 == 0) {  // plausible length prefix
      const std::uint64_t n = bytes.size() - 8 - (rng() % (bytes.size() - 7));
      for (int k = 0; k < 8; ++k) bytes[k] = static_cast<std::byte>((n >> (8 * k)) & 0xff);
    }
    EXPECT_THROW((void)nn::parse_safetensors(bytes, "fuzz"), std::runtime_error);
  }
}

TEST(NnWeights, ChecksumMismatchIsNamed) {
  auto bytes = valid_file();
  bytes[bytes.size() - 2] ^= std::byte{0x10};
  EXPECT_NE(error_of(bytes).find("checksum mismatch"), std::string::npos) << error_of(bytes);
}

TEST(NnWeights, MissingExtraAndMisshapenTensorsAreNamed) {
  const auto missing =
      edited([](nn::SafeTensorsFile& f) { f.tensors.erase("resBlock7.bn2.shift"); });
  EXPECT_NE(error_of(missing).find("missing tensors: resBlock7.bn2.shift"), std::string::npos)
      << error_of(missing);
  const auto extra = edited([](nn::SafeTensorsFile& f) {
    f.tensors["resBlock7.bn2.running_mean"] =
        nn::SafeTensor{nn::DType::kF32, {128}, std::vector<float>(128), {}};
  });
  EXPECT_NE(error_of(extra).find("unexpected tensors: resBlock7.bn2.running_mean"),
            std::string::npos)
      << error_of(extra);
  const auto shape = edited([](nn::SafeTensorsFile& f) {
    f.tensors["logits.weight"] =
        nn::SafeTensor{nn::DType::kF32, {3, 32}, std::vector<float>(96), {}};
  });
  EXPECT_NE(error_of(shape).find("'logits.weight' has shape [3, 32], expected [3, 32, 1, 1]"),
            std::string::npos)
      << error_of(shape);
  const auto nan = edited([](nn::SafeTensorsFile& f) { f.tensors["logits.bias"].data[1] = NAN; });
  EXPECT_NE(error_of(nan).find("non-finite"), std::string::npos) << error_of(nan);
}

TEST(NnWeights, AbsurdButFiniteWeightsAreRefusedNamingTheTensor) {
  // Finite, so no non-finite check catches them, yet the first convolution overflows to inf.
  const auto huge =
      edited([](nn::SafeTensorsFile& f) { f.tensors["resBlock7.conv3.weight"].data[42] = -1e38f; });
  EXPECT_NE(error_of(huge).find("tensor 'resBlock7.conv3.weight' holds -1e+38 at index 42"),
            std::string::npos)
      << error_of(huge);
  const auto large_bias =
      edited([](nn::SafeTensorsFile& f) { f.tensors["logits.bias"].data[0] = 2e5f; });
  EXPECT_NE(error_of(large_bias).find("tensor 'logits.bias' holds 200000 at index 0"),
            std::string::npos)
      << error_of(large_bias);
}

TEST(NnWeights, WrongArchitectureVersionOrKeyIsRefused) {
  const auto version = edited([](nn::SafeTensorsFile& f) { f.metadata["version"] = "2"; });
  EXPECT_NE(error_of(version).find("version is '2'"), std::string::npos) << error_of(version);
  const auto arch =
      edited([](nn::SafeTensorsFile& f) { f.metadata["architecture"] = "WeatherNet"; });
  EXPECT_NE(error_of(arch).find("WeatherNet"), std::string::npos) << error_of(arch);
  const auto key = edited([](nn::SafeTensorsFile& f) { f.metadata["temporal_knn_key"] = "y"; });
  EXPECT_NE(error_of(key).find("temporal_knn_key"), std::string::npos) << error_of(key);
  const auto no_sum = edited([](nn::SafeTensorsFile& f) { f.metadata.erase("checksum"); }, false);
  EXPECT_NE(error_of(no_sum).find("checksum"), std::string::npos) << error_of(no_sum);
  const auto norm =
      edited([](nn::SafeTensorsFile& f) { f.metadata["normalisation"] = R"({"mean": [1]})"; });
  EXPECT_NE(error_of(norm).find("normalisation"), std::string::npos) << error_of(norm);
  const auto px =
      edited([](nn::SafeTensorsFile& f) { f.metadata["temporal_knn_key"] = "previous_x"; });
  EXPECT_EQ(nn::Weights::from_file(nn::parse_safetensors(px), "px").temporal_knn_key(),
            nn::TemporalKnnKey::kPreviousX);
}

namespace {

// `edited` on a quantized file instead of the float one.
std::vector<std::byte> edited_quantized(const std::function<void(nn::SafeTensorsFile&)>& edit) {
  static const std::vector<std::byte> bytes =
      nn::Weights::random(7)
          .with_quantization(
              [] {
                std::map<std::string, nn::ActivationQuant> q;
                int i = 0;
                for (const auto& name : nn::quantized_activations())
                  q[name] = {0.01f * ++i, i % 2 ? 0 : 128};
                return q;
              }(),
              {{"precision", "int8"}})
          .to_safetensors();
  return edited(edit, true, bytes);
}

}  // namespace

TEST(NnWeights, QuantizedWeightsRoundTripWithTheirScales) {
  const auto bytes = edited_quantized([](nn::SafeTensorsFile&) {});
  EXPECT_EQ(error_of(bytes), "");
  const auto w = nn::Weights::from_file(nn::parse_safetensors(bytes, "q"), "q");
  ASSERT_TRUE(w.quantized());
  EXPECT_FLOAT_EQ(w.activation_quant("knn.spatial").scale, 0.01f);
  EXPECT_EQ(w.activation_quant("knn.spatial").zero_point, 0);
  EXPECT_EQ(w.activation_quant("knn.temporal").zero_point, 128);
  EXPECT_EQ(w.metadata().at("precision"), "int8");
  EXPECT_FALSE(nn::Weights::random(7).quantized());
  EXPECT_THROW((void)nn::Weights::random(7).activation_quant("knn.spatial"), std::out_of_range);
}

TEST(NnWeights, BadActivationScalesAreNamed) {
  const auto missing = edited_quantized(
      [](nn::SafeTensorsFile& f) { f.tensors.erase("quant.upBlock6.conv2.scale"); });
  EXPECT_NE(error_of(missing).find("quant.upBlock6.conv2.scale"), std::string::npos)
      << error_of(missing);
  const auto zero = edited_quantized(
      [](nn::SafeTensorsFile& f) { f.tensors["quant.resBlock1.conv1.scale"].data[0] = 0.0f; });
  EXPECT_NE(error_of(zero).find("resBlock1.conv1"), std::string::npos) << error_of(zero);
  const auto nan = edited_quantized(
      [](nn::SafeTensorsFile& f) { f.tensors["quant.resBlock1.conv1.scale"].data[0] = NAN; });
  EXPECT_NE(error_of(nan).find("finite"), std::string::npos) << error_of(nan);
  const auto big = edited_quantized(
      [](nn::SafeTensorsFile& f) { f.tensors["quant.knn.spatial.zero_point"].data[0] = 300.0f; });
  EXPECT_NE(error_of(big).find("quant.knn.spatial.zero_point"), std::string::npos) << error_of(big);
  const auto frac = edited_quantized(
      [](nn::SafeTensorsFile& f) { f.tensors["quant.knn.spatial.zero_point"].data[0] = 1.5f; });
  EXPECT_NE(error_of(frac).find("whole number"), std::string::npos) << error_of(frac);
  const auto shape = edited_quantized([](nn::SafeTensorsFile& f) {
    f.tensors["quant.knn.spatial.scale"].data = {1.0f, 2.0f};
    f.tensors["quant.knn.spatial.scale"].shape = {2};
  });
  EXPECT_NE(error_of(shape).find("one F32 value"), std::string::npos) << error_of(shape);
  const auto stray = edited_quantized([](nn::SafeTensorsFile& f) {
    nn::SafeTensor t;
    t.shape = {1};
    t.data = {1.0f};
    f.tensors["quant.resBlock9.conv1.scale"] = t;
  });
  EXPECT_NE(error_of(stray).find("quant.resBlock9.conv1.scale"), std::string::npos)
      << error_of(stray);
  std::map<std::string, nn::ActivationQuant> partial = {{"knn.spatial", {0.1f, 0}}};
  EXPECT_THROW((void)nn::Weights::random(1).with_quantization(partial, {}), std::invalid_argument);
}
