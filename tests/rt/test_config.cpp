#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "common/test_data.hpp"
#include "ldn/rt/assembler.hpp"
#include "ldn/rt/config.hpp"
#include "ldn/rt/factory.hpp"

namespace ldn::rt {
namespace {

std::string error_of(const std::string& yaml) {
  try {
    (void)parse_config(yaml, "test.yaml");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(ConfigExamples, EveryShippedConfigParses) {
  const auto dir = ldn::test::source_file("config");
  int count = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".yaml") continue;
    SCOPED_TRACE(entry.path().filename().string());
    Config c;
    ASSERT_NO_THROW(c = load_config(entry.path()));
    EXPECT_EQ(c.source, entry.path());
    // Every sensor's configuration filters with a shipped model (models/README.md).
    EXPECT_EQ(c.filter.type, FilterType::kDenoiseNet);
    EXPECT_TRUE(std::filesystem::exists(c.filter.model)) << c.filter.model;
    ++count;
  }
  EXPECT_EQ(count, 7);  // vlp16, vlp32c, vls128, hdl64e, demo-hdl64e, os1-64, os1-128
  const Config vlp = load_config(dir / "vlp16.yaml");
  EXPECT_EQ(vlp.sensor.model, "VLP-16");
  EXPECT_EQ(vlp.sensor.port, 2368);
  ASSERT_TRUE(vlp.sensor.rpm.has_value());
  EXPECT_DOUBLE_EQ(*vlp.sensor.rpm, 600.0);
  EXPECT_EQ(vlp.filter.type, FilterType::kDenoiseNet);
  EXPECT_EQ(vlp.filter.precision, core::nn::Precision::kInt8);
  EXPECT_EQ(vlp.filter.model.filename(), "4denoisenet-lidar-int8.safetensors");
  // The documented file spells out every classical key; spot-check that they land.
  // auto: the sensor's own resolution, from the range image the filter is prepared for.
  EXPECT_FLOAT_EQ(vlp.filter.classical.dror.azimuth_resolution_deg, 0.0f);
  EXPECT_FLOAT_EQ(vlp.filter.classical.dror.radius_multiplier, 10.0f);
  EXPECT_EQ(vlp.filter.classical.dror.min_neighbours, 1u);
  EXPECT_EQ(vlp.filter.classical.dror.window.half_rows, 2u);
  EXPECT_EQ(vlp.filter.classical.dror.window.half_cols, 4u);
  EXPECT_EQ(vlp.filter.classical.dsor.neighbours, 5u);
  EXPECT_FLOAT_EQ(vlp.filter.classical.lior.detection_range_m, 71.235f);
  EXPECT_FLOAT_EQ(vlp.filter.classical.free_space.margin_m, 0.3f);
  EXPECT_EQ(vlp.filter.classical.free_space.empty_previous, core::filters::EmptyPrevious::kIgnore);
  EXPECT_EQ(vlp.pipeline.overload, OverloadPolicy::kDropOldest);
  EXPECT_TRUE(vlp.pipeline.degraded_enabled);  // DROR when the network falls behind
  EXPECT_EQ(vlp.dds.prefix, "lidar");
  EXPECT_TRUE(vlp.dds.points);
  EXPECT_FALSE(vlp.dds.points_raw);
  const Config os = load_config(dir / "os1-128.yaml");
  EXPECT_EQ(os.sensor.port, 7502);
  EXPECT_EQ(os.dds.layout, CloudLayout::kDense);
  EXPECT_TRUE(os.sensor.metadata.is_absolute() || os.sensor.metadata.has_parent_path());
  EXPECT_EQ(os.sensor.metadata.filename(), "OS-1-128_v2.3.0_1024x10.json");
  const Config hdl = load_config(dir / "hdl64e.yaml");
  EXPECT_TRUE(hdl.pipeline.degraded_enabled);
  EXPECT_EQ(hdl.pipeline.filter.cpu, -1);  // unpinned: the engine's threads use both cores
  EXPECT_EQ(hdl.pipeline.receive.priority, 60);
  EXPECT_EQ(hdl.pipeline.queue_depth, 2u);
  EXPECT_EQ(hdl.filter.type, FilterType::kDenoiseNet);
  EXPECT_EQ(hdl.filter.precision, core::nn::Precision::kInt8);
  EXPECT_EQ(hdl.filter.model.filename(), "4denoisenet-lidar-int8.safetensors");
}

TEST(ConfigExamples, MinimalConfigTakesDefaults) {
  const Config c = parse_config("sensor: {model: VLP-16}\n", "min.yaml");
  EXPECT_EQ(c.sensor.port, 2368);
  EXPECT_EQ(c.filter.type, FilterType::kPassThrough);
  EXPECT_DOUBLE_EQ(c.pipeline.deadline_ms, 0.0);
  EXPECT_EQ(c.dds.domain, 0u);
  EXPECT_EQ(c.dds.layout, CloudLayout::kOrganized);
  EXPECT_TRUE(c.dds.status);
  EXPECT_DOUBLE_EQ(c.filter.intensity_scale, 1.0);
  EXPECT_DOUBLE_EQ(parse_config("sensor: {model: VLP-16}\nfilter: {intensity_scale: 0}\n", "x.yaml")
                       .filter.intensity_scale,
                   0.0);
}

TEST(ConfigSensor, TimeSourceIsReceiveUnlessSensorIsAsked) {
  EXPECT_EQ(parse_config("sensor: {model: VLP-16}\n", "t.yaml").sensor.time_source,
            TimeSource::kReceive);
  EXPECT_EQ(parse_config("sensor: {time_source: sensor}\n", "t.yaml").sensor.time_source,
            TimeSource::kSensor);
  EXPECT_EQ(load_config(ldn::test::source_file("config/vlp16.yaml")).sensor.time_source,
            TimeSource::kReceive);
  const std::string error = error_of("sensor: {time_source: gps}\n");
  EXPECT_NE(error.find("sensor.time_source"), std::string::npos) << error;
  EXPECT_NE(error.find("receive, sensor"), std::string::npos) << error;
  EXPECT_EQ(time_source_from_name("sensor"), TimeSource::kSensor);
  EXPECT_FALSE(time_source_from_name("ptp").has_value());
}

TEST(ConfigSensor, HeaderStampFollowsTheTimeSource) {
  core::FrameInfo info;
  info.start_time_ns = 1'234;
  info.receive_time_ns = 5'678;
  EXPECT_EQ(frame_stamp_ns(info, TimeSource::kReceive), 5'678);
  EXPECT_EQ(frame_stamp_ns(info, TimeSource::kSensor), 1'234);
}

TEST(ConfigErrors, UnknownKeyIsNamedWithItsPath) {
  const auto e = error_of("sensor: {model: VLP-16}\npipeline:\n  deadline_ms: 50\n  dedline: 3\n");
  EXPECT_NE(e.find("test.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("pipeline.dedline"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
  const auto top = error_of("sensor: {model: VLP-16}\nfilters: {}\n");
  EXPECT_NE(top.find("filters"), std::string::npos) << top;
  const auto nested = error_of("sensor: {model: VLP-16}\ndds: {topics: {point: true}}\n");
  EXPECT_NE(nested.find("dds.topics.point"), std::string::npos) << nested;
}

TEST(ConfigErrors, WrongTypesAreNamed) {
  const auto e1 = error_of("sensor: {model: VLP-16, port: lots}\n");
  EXPECT_NE(e1.find("sensor.port"), std::string::npos) << e1;
  EXPECT_NE(e1.find("integer"), std::string::npos) << e1;
  const auto e2 = error_of("sensor: {model: VLP-16}\ndds: {topics: {points: maybe}}\n");
  EXPECT_NE(e2.find("dds.topics.points"), std::string::npos) << e2;
  const auto e3 = error_of("sensor: {model: VLP-16}\npipeline: {deadline_ms: [1, 2]}\n");
  EXPECT_NE(e3.find("pipeline.deadline_ms"), std::string::npos) << e3;
  const auto e4 = error_of("sensor: [1, 2]\n");
  EXPECT_NE(e4.find("sensor"), std::string::npos) << e4;
  EXPECT_NE(e4.find("mapping"), std::string::npos) << e4;
  const auto e5 = error_of("sensor: {model: VLP-16}\nfilter: {type: magic}\n");
  EXPECT_NE(e5.find("filter.type"), std::string::npos) << e5;
  EXPECT_NE(e5.find("passthrough"), std::string::npos) << e5;
}

TEST(ConfigErrors, OutOfRangeValuesAreNamed) {
  const auto e1 = error_of("sensor: {model: VLP-16, port: 70000}\n");
  EXPECT_NE(e1.find("sensor.port"), std::string::npos) << e1;
  EXPECT_NE(e1.find("70000"), std::string::npos) << e1;
  const auto e2 = error_of("sensor: {model: VLP-16}\nfilter: {threshold: 1.5}\n");
  EXPECT_NE(e2.find("filter.threshold"), std::string::npos) << e2;
  const auto e2b = error_of("sensor: {model: VLP-16}\nfilter: {intensity_scale: -1}\n");
  EXPECT_NE(e2b.find("filter.intensity_scale"), std::string::npos) << e2b;
  const auto e3 = error_of("sensor: {model: VLP-16}\npipeline: {deadline_ms: -1}\n");
  EXPECT_NE(e3.find("pipeline.deadline_ms"), std::string::npos) << e3;
  const auto e4 =
      error_of("sensor: {model: VLP-16}\npipeline: {stages: {filter: {priority: 120}}}\n");
  EXPECT_NE(e4.find("pipeline.stages.filter.priority"), std::string::npos) << e4;
  const auto e5 = error_of("sensor: {model: VLP-16}\ndds: {domain: 300}\n");
  EXPECT_NE(e5.find("dds.domain"), std::string::npos) << e5;
  const auto e6 = error_of("sensor: {model: VLP-16, source_address: 300.1.1.1}\n");
  EXPECT_NE(e6.find("sensor.source_address"), std::string::npos) << e6;
  const auto e7 = error_of("sensor: {model: VLP-16}\ndds: {prefix: /lidar/}\n");
  EXPECT_NE(e7.find("dds.prefix"), std::string::npos) << e7;
}

TEST(ConfigErrors, DuplicateKeyIsRejectedNotSilentlyDropped) {
  const auto top = error_of("sensor: {model: VLP-16}\nsensor: {model: HDL-32E}\n");
  EXPECT_NE(top.find("test.yaml: sensor: duplicate key"), std::string::npos) << top;
  const auto nested = error_of("sensor: {model: VLP-16, port: 2368, port: 2369}\n");
  EXPECT_NE(nested.find("sensor.port: duplicate key"), std::string::npos) << nested;
  const auto deep = error_of(
      "sensor: {model: VLP-16}\npipeline:\n  stages:\n    filter: {cpu: 1}\n    filter: {cpu: 2}\n");
  EXPECT_NE(deep.find("pipeline.stages.filter: duplicate key"), std::string::npos) << deep;
}

TEST(ConfigErrors, SecondYamlDocumentIsRejected) {
  const auto e = error_of("sensor: {model: VLP-16}\n---\nsensor: {model: HDL-32E}\n");
  EXPECT_NE(e.find("test.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("more than one YAML document"), std::string::npos) << e;
  // A leading document marker alone is one document.
  EXPECT_EQ(parse_config("---\nsensor: {model: VLP-16}\n", "t.yaml").sensor.model, "VLP-16");
}

// fuzz/corpus/rt_config/comma-stream: yaml-cpp 0.7's LoadAll never returned on a stream like
// "," (an empty document each turn, until memory ran out). Each is refused with a message.
TEST(ConfigErrors, StreamsThatLoopedYamlCppAreRefused) {
  for (const std::string yaml : {",", "\n,\n", "sensor: {model: VLP-16}\n,", "---\n,\n---\n,"}) {
    const auto e = error_of(yaml);
    EXPECT_NE(e.find("test.yaml"), std::string::npos) << "'" << yaml << "': " << e;
  }
  // A second document that is empty (a trailing marker) adds nothing: still one pipeline.
  EXPECT_EQ(parse_config("sensor: {model: VLP-16}\n---\n", "t.yaml").sensor.model, "VLP-16");
}

TEST(ConfigErrors, IntegerBeyond64BitsIsOutOfRangeNotNegativeOrNotAnInteger) {
  const auto big = error_of("sensor: {model: VLP-16, port: 18446744073709551615}\n");
  EXPECT_NE(big.find("sensor.port: must be in [1, 65535], got '18446744073709551615'"),
            std::string::npos)
      << big;
  const auto negative = error_of("sensor: {model: VLP-16, port: -18446744073709551616}\n");
  EXPECT_NE(negative.find("sensor.port: must be in [1, 65535]"), std::string::npos) << negative;
  const auto depth =
      error_of("sensor: {model: VLP-16}\npipeline: {queue_depth: 99999999999999999999}\n");
  EXPECT_NE(depth.find("pipeline.queue_depth: must be in [1, 16]"), std::string::npos) << depth;
  const auto text = error_of("sensor: {model: VLP-16, port: 12ab}\n");
  EXPECT_NE(text.find("must be an integer"), std::string::npos) << text;
}

// A multi-megabyte value (1 MB here; the cut does not depend on the size) is named, not echoed.
TEST(ConfigErrors, HugeValueIsCutInTheMessage) {
  const std::string huge(1u << 20, 'x');
  for (const std::string& yaml :
       {"sensor:\n  model: " + huge + "\n", "sensor:\n  model: VLP-16\n  port: " + huge + "\n",
        "sensor: {model: VLP-16}\nfilter:\n  type: " + huge + "\n",
        "sensor:\n  model: VLP-16\n  ? " + huge + "\n  : 1\n"}) {
    const auto e = error_of(yaml);
    EXPECT_FALSE(e.empty());
    EXPECT_LT(e.size(), 400u) << e.substr(0, 400);
    EXPECT_NE(e.find("1048576 bytes"), std::string::npos) << e.substr(0, 400);
  }
}

// rpm is the only rate a configuration gives; anything a sensor cannot spin at is refused.
TEST(ConfigErrors, RotationRateOutsideWhatASensorDoesIsRejected) {
  for (const char* rpm : {"0", "-60", "1e308", ".nan", ".inf", "59", "1501"}) {
    SCOPED_TRACE(rpm);
    const auto e = error_of(std::string("sensor: {model: VLP-16, rpm: ") + rpm + "}\n");
    EXPECT_NE(e.find("sensor.rpm: must be in [60, 1500]"), std::string::npos) << e;
  }
}

TEST(ConfigErrors, SensorRequirementsAreChecked) {
  const auto e1 = error_of("sensor: {model: OS-1-64}\n");
  EXPECT_NE(e1.find("sensor.metadata"), std::string::npos) << e1;
  const auto e2 = error_of("sensor: {model: HDL-64E-S3}\n");
  EXPECT_NE(e2.find("sensor.calibration"), std::string::npos) << e2;
  const auto e3 = error_of("sensor: {model: VLP-99}\n");
  EXPECT_NE(e3.find("sensor.model"), std::string::npos) << e3;
  const auto e4 = error_of("sensor: {model: VLP-16}\nfilter: {type: 4dn}\n");
  EXPECT_NE(e4.find("filter.model"), std::string::npos) << e4;
  const auto e5 = error_of("filter: {type: dror}\n");
  EXPECT_NE(e5.find("sensor"), std::string::npos) << e5;
  const auto e6 = error_of("");
  EXPECT_NE(e6.find("empty"), std::string::npos) << e6;
  const auto e7 = error_of("sensor: {model: VLP-16\n");
  EXPECT_NE(e7.find("YAML"), std::string::npos) << e7;
}

TEST(ConfigFilter, EveryTypeIsAccepted) {
  struct Case {
    const char* text;
    FilterType type;
  };
  for (const Case c : {Case{"passthrough", FilterType::kPassThrough},
                       Case{"dror", FilterType::kDror}, Case{"dsor", FilterType::kDsor},
                       Case{"lior", FilterType::kLior}, Case{"freespace", FilterType::kFreeSpace},
                       Case{"freespace+dror", FilterType::kFreeSpaceDror}}) {
    SCOPED_TRACE(c.text);
    const Config config = parse_config(
        std::string("sensor: {model: VLP-16}\nfilter: {type: ") + c.text + "}\n", "t.yaml");
    EXPECT_EQ(config.filter.type, c.type);
    EXPECT_STREQ(to_string(config.filter.type), c.text);
  }
  const Config fourdn = parse_config(
      "sensor: {model: VLP-16}\nfilter: {type: 4dn, model: m.safetensors}\n", "t.yaml");
  EXPECT_EQ(fourdn.filter.type, FilterType::kDenoiseNet);
}

TEST(ConfigFilter, PrecisionIsFp32OrInt8) {
  const std::string base =
      "sensor: {model: VLP-16}\nfilter: {type: 4dn, model: m.safetensors, precision: ";
  EXPECT_EQ(parse_config(base + "int8}\n", "t.yaml").filter.precision, core::nn::Precision::kInt8);
  EXPECT_EQ(parse_config(base + "fp32}\n", "t.yaml").filter.precision, core::nn::Precision::kFp32);
  const auto bf16 = error_of(base + "bf16}\n");
  EXPECT_NE(bf16.find("filter.precision"), std::string::npos) << bf16;
  EXPECT_NE(bf16.find("bf16"), std::string::npos) << bf16;
  const auto other = error_of(base + "int4}\n");
  EXPECT_NE(other.find("filter.precision"), std::string::npos) << other;
}

TEST(ConfigFilter, BackendIsOneOfTheEnginesBackends) {
  const std::string base = "sensor: {model: VLP-16}\nfilter: {type: 4dn, model: m.safetensors";
  EXPECT_EQ(parse_config(base + "}\n", "t.yaml").filter.backend, core::nn::Backend::kNative);
  for (const auto backend :
       {core::nn::Backend::kPortable, core::nn::Backend::kOnednn, core::nn::Backend::kNative}) {
    SCOPED_TRACE(core::nn::to_string(backend));
    const Config c =
        parse_config(base + ", backend: " + core::nn::to_string(backend) + "}\n", "t.yaml");
    EXPECT_EQ(c.filter.backend, backend);
  }
  const auto e = error_of(base + ", backend: cuda}\n");
  EXPECT_NE(e.find("filter.backend: must be one of onednn, portable, native, got 'cuda'"),
            std::string::npos)
      << e;
}

TEST(ConfigFilter, ClassicalSectionsMapOntoTheCoreParameters) {
  const Config c = parse_config(
      "sensor: {model: VLP-16}\n"
      "filter:\n"
      "  type: freespace+dror\n"
      "  dror: {radius_multiplier: 2.5, azimuth_resolution_deg: 0.4, min_search_radius_m: 0.1,\n"
      "         min_neighbours: 4, half_window_rows: 1, half_window_cols: 3, wrap_columns: false}\n"
      "  dsor: {neighbours: 8, std_multiplier: 0.02, range_multiplier: 0.07,\n"
      "         half_window_rows: 3, half_window_cols: 5}\n"
      "  lior: {intensity_threshold: 12, detection_range_m: 50, search_radius_m: 0.2,\n"
      "         min_neighbours: 2, half_window_rows: 1, half_window_cols: 1}\n"
      "  freespace: {margin_m: 0.5, relative_margin: 0.1, empty_previous: free,\n"
      "              surface: farthest, half_window_rows: 1, half_window_cols: 2}\n",
      "t.yaml");
  const auto& s = c.filter.classical;
  EXPECT_EQ(c.filter.type, FilterType::kFreeSpaceDror);
  EXPECT_FLOAT_EQ(s.dror.radius_multiplier, 2.5f);
  EXPECT_FLOAT_EQ(s.dror.azimuth_resolution_deg, 0.4f);
  EXPECT_FLOAT_EQ(s.dror.min_search_radius_m, 0.1f);
  EXPECT_EQ(s.dror.min_neighbours, 4u);
  EXPECT_EQ(s.dror.window.half_rows, 1u);
  EXPECT_EQ(s.dror.window.half_cols, 3u);
  EXPECT_FALSE(s.dror.window.wrap_columns);
  EXPECT_EQ(s.dsor.neighbours, 8u);
  EXPECT_FLOAT_EQ(s.dsor.std_multiplier, 0.02f);
  EXPECT_FLOAT_EQ(s.dsor.range_multiplier, 0.07f);
  EXPECT_EQ(s.dsor.window.half_rows, 3u);
  EXPECT_EQ(s.dsor.window.half_cols, 5u);
  EXPECT_TRUE(s.dsor.window.wrap_columns);
  EXPECT_FLOAT_EQ(s.lior.intensity_threshold, 12.0f);
  EXPECT_FLOAT_EQ(s.lior.detection_range_m, 50.0f);
  EXPECT_FLOAT_EQ(s.lior.search_radius_m, 0.2f);
  EXPECT_EQ(s.lior.min_neighbours, 2u);
  EXPECT_FLOAT_EQ(s.free_space.margin_m, 0.5f);
  EXPECT_FLOAT_EQ(s.free_space.relative_margin, 0.1f);
  EXPECT_EQ(s.free_space.empty_previous, core::filters::EmptyPrevious::kFree);
  EXPECT_EQ(s.free_space.surface, core::filters::PreviousSurface::kFarthest);
  EXPECT_EQ(s.free_space.window.half_rows, 1u);
  EXPECT_EQ(s.free_space.window.half_cols, 2u);
  // Absent keys keep the core defaults.
  const Config d = parse_config("sensor: {model: VLP-16}\nfilter: {type: dror}\n", "t.yaml");
  const core::filters::DrorParams defaults;
  EXPECT_FLOAT_EQ(d.filter.classical.dror.azimuth_resolution_deg, defaults.azimuth_resolution_deg);
  EXPECT_EQ(d.filter.classical.dror.min_neighbours, defaults.min_neighbours);
  EXPECT_EQ(d.filter.classical.dror.window.half_cols, defaults.window.half_cols);
}

TEST(ConfigFilter, BadClassicalKeysAreNamed) {
  struct Case {
    const char* filter_yaml;
    const char* key;
    const char* problem;
  };
  for (const Case c : {
           // rt's former DROR keys are gone: core DROR has no range cut-off, and it spells
           // neighbours the British way.
           Case{"{dror: {max_range_m: 71}}", "filter.dror.max_range_m", "unknown key"},
           Case{"{dror: {min_neighbors: 3}}", "filter.dror.min_neighbors", "unknown key"},
           Case{"{dror: {radius_multiplier: 0}}", "filter.dror.radius_multiplier", "must be in"},
           Case{"{dror: {azimuth_resolution_deg: 0}}", "filter.dror.azimuth_resolution_deg",
                "must be in"},
           Case{"{dror: {min_neighbours: 0}}", "filter.dror.min_neighbours", "must be in"},
           Case{"{dror: {min_neighbours: many}}", "filter.dror.min_neighbours", "integer"},
           Case{"{dror: {half_window_rows: 0, half_window_cols: 0}}",
                "filter.dror.half_window_cols", "at least one neighbour"},
           Case{"{dror: {wrap_columns: 1}}", "filter.dror.wrap_columns", "true or false"},
           Case{"{dror: [1, 2]}", "filter.dror", "mapping"},
           Case{"{dsor: {neighbours: 33}}", "filter.dsor.neighbours", "must be in"},
           Case{"{dsor: {range_multiplier: -1}}", "filter.dsor.range_multiplier", "must be in"},
           Case{"{dsor: {k: 5}}", "filter.dsor.k", "unknown key"},
           Case{"{lior: {search_radius_m: 0}}", "filter.lior.search_radius_m", "must be in"},
           Case{"{lior: {intensity_threshold: dim}}", "filter.lior.intensity_threshold", "number"},
           Case{"{freespace: {margin_m: -0.1}}", "filter.freespace.margin_m", "must be in"},
           Case{"{freespace: {empty_previous: maybe}}", "filter.freespace.empty_previous",
                "ignore, veto, free"},
           Case{"{freespace: {surface: middle}}", "filter.freespace.surface", "nearest, farthest"},
           Case{"{free_space: {}}", "filter.free_space", "unknown key"},
           Case{"{type: freespace-dror}", "filter.type", "freespace+dror"},
       }) {
    SCOPED_TRACE(c.filter_yaml);
    const auto e =
        error_of(std::string("sensor: {model: VLP-16}\nfilter: ") + c.filter_yaml + "\n");
    EXPECT_NE(e.find("test.yaml"), std::string::npos) << e;
    EXPECT_NE(e.find(c.key), std::string::npos) << e;
    EXPECT_NE(e.find(c.problem), std::string::npos) << e;
  }
  // A free-space window of one pixel is the default and valid (it compares the pixel itself).
  EXPECT_EQ(error_of("sensor: {model: VLP-16}\nfilter: {freespace: {half_window_rows: 0, "
                     "half_window_cols: 0}}\n"),
            "");
}

TEST(ConfigErrors, MissingModelFileIsNamedBeforeStart) {
  const auto dir = std::filesystem::temp_directory_path();
  Config c = parse_config(
      "sensor: {model: VLP-16}\nfilter: {type: 4dn, model: no-such-model.safetensors}\n",
      "run.yaml", dir);
  c.source = "run.yaml";
  try {
    check_files(c);
    FAIL() << "missing model accepted";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("filter.model"), std::string::npos) << what;
    EXPECT_NE(what.find("no-such-model.safetensors"), std::string::npos) << what;
  }
}

TEST(ConfigErrors, UnreadableFileIsAClearError) {
  try {
    (void)load_config("/nonexistent/dir/x.yaml");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/x.yaml"), std::string::npos);
  }
}

// A live run prepares its pool and filter from the configuration: the geometry promised there
// must be what the decoder then produces.
TEST(ConfigFactory, ExpectedGeometryIsWhatTheStreamDecodesTo) {
  const auto dir = ldn::test::source_file("config");
  struct Case {
    const char* config;
    const char* capture;
  };
  for (const Case& c : {Case{"hdl64e.yaml", "pcaps/snowy_hdl64e.pcap"},
                        Case{"demo-hdl64e.yaml", "pcaps/snowy_hdl64e.pcap"}}) {
    SCOPED_TRACE(c.config);
    const Config config = load_config(dir / c.config);
    const auto expected = expected_geometry(config.sensor);
    ASSERT_TRUE(expected.has_value());
    const auto decoded = probe_geometry(ldn::test::source_file(c.capture),
                                        router_options(config.sensor), udp_filter(config.sensor));
    ASSERT_TRUE(decoded.has_value());
    EXPECT_EQ(*expected, *decoded);
  }
  const auto meta = ldn::test::source_file("pcaps/snowy_os1-64.json");
  const Config ouster = parse_config(
      "sensor: {model: OS-1-64, port: 7502, metadata: " + meta.string() + "}\n", "os.yaml");
  const auto from_metadata = expected_geometry(ouster.sensor);
  ASSERT_TRUE(from_metadata.has_value());
  EXPECT_EQ(*from_metadata,
            *probe_geometry(ldn::test::source_file("pcaps/snowy_os1-64.pcap"),
                            router_options(ouster.sensor), udp_filter(ouster.sensor)));
  const Config vlp = load_config(dir / "vlp16.yaml");
  ASSERT_TRUE(expected_geometry(vlp.sensor).has_value());
  EXPECT_EQ(expected_geometry(vlp.sensor)->rows, 16u);
  // The packets decide: auto model, auto return mode, or no rpm.
  EXPECT_FALSE(expected_geometry(parse_config("sensor: {model: auto}\n", "a.yaml").sensor));
  EXPECT_FALSE(expected_geometry(
      parse_config("sensor: {model: VLP-16, rpm: 600, return_mode: auto}\n", "b.yaml").sensor));
  EXPECT_FALSE(expected_geometry(parse_config("sensor: {model: VLP-16}\n", "c.yaml").sensor));
}

TEST(ConfigFactory, ConfigMapsOntoDriverAndSocketOptions) {
  const Config c = parse_config(
      "sensor: {model: VLP-32C, port: 2370, source_address: 192.168.1.201, cut_angle_deg: 90,"
      " return_mode: strongest, rpm: 1200}\n",
      "f.yaml");
  const auto ro = router_options(c.sensor);
  EXPECT_EQ(ro.model, "VLP-32C");
  EXPECT_DOUBLE_EQ(ro.cut_angle_deg, 90.0);
  EXPECT_FALSE(ro.keep_second_return);
  ASSERT_TRUE(ro.rpm.has_value());
  const auto f = udp_filter(c.sensor);
  EXPECT_EQ(f.dst_port, 2370);
  EXPECT_EQ(f.src_ip, 0xC0A801C9u);
  const auto rc = receiver_config(c.sensor);
  EXPECT_EQ(rc.port, 2370);
  EXPECT_EQ(rc.source_address.value_or(""), "192.168.1.201");
  EXPECT_NE(make_filter(c.filter), nullptr);
  FilterConfig fourdn;
  fourdn.type = FilterType::kDenoiseNet;
  EXPECT_THROW((void)make_filter(fourdn), std::runtime_error);
}

}  // namespace
}  // namespace ldn::rt
