// node check_mcap.mjs FILE.mcap SUMMARY.json FRAME_ID TOPIC...
// Opens a recording with @mcap/core's indexed reader (summary and chunk CRCs checked), checks
// the data section CRC, reads every message through the chunk and message indexes, decodes
// each with Foxglove's ROS 2 deserializer and checks it, and compares the message counts
// with what the run reports it published and recorded (its --json summary).
import { readFile } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { crc32 } from "@foxglove/crc";
import { decompress } from "fzstd";
import { check, expectEqual, officialReader, shape, textReader } from "./ros2_decode.mjs";
import { parse } from "@foxglove/rosmsg";
import { ros2humble } from "@foxglove/rosmsg-msgs-common";

const [file, summaryFile, frameId, ...topics] = process.argv.slice(2);
const bytes = new Uint8Array(await readFile(file));
const summary = JSON.parse(await readFile(summaryFile, "utf8"));
const readable = {
  size: async () => BigInt(bytes.byteLength),
  read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) },
});
expectEqual(reader.header.profile, "ros2", "header profile");

// Data section CRC: everything before the DataEnd record (its opcode 0x0F, length 4, CRC).
const dataEnd = reader.footer.summaryStart - 13n;
check(bytes[Number(dataEnd)] === 0x0f, "no DataEnd record before the summary");
const stored = new DataView(bytes.buffer).getUint32(Number(dataEnd) + 9, true);
expectEqual(crc32(bytes.subarray(0, Number(dataEnd))), stored, "data section CRC");

// The schemas must be the official definitions (PointCloud2) or parse (status).
const readers = new Map();
for (const channel of reader.channelsById.values()) {
  const schema = reader.schemasById.get(channel.schemaId);
  expectEqual(schema.encoding, "ros2msg", `${channel.topic}: schema encoding`);
  expectEqual(channel.messageEncoding, "cdr", `${channel.topic}: message encoding`);
  const qos = channel.metadata.get("offered_qos_profiles") ?? "";
  check(qos.startsWith("- history: 1\n  depth: 1\n  reliability: 1\n  durability: 2\n"),
        `${channel.topic}: offered_qos_profiles ${qos}`);
  const text = new TextDecoder().decode(schema.data);
  if (schema.name === "sensor_msgs/msg/PointCloud2") {
    const parsed = shape(parse(text, { ros2: true }));
    const official = shape([ros2humble["sensor_msgs/PointCloud2"]]);
    expectEqual(parsed[0].fields, official[0].fields, "PointCloud2 schema vs official");
    readers.set(channel.id, officialReader("sensor_msgs/PointCloud2"));
  } else {
    expectEqual(schema.name, "ldn/msg/PipelineStatus", `${channel.topic}: schema name`);
    readers.set(channel.id, textReader(text));
  }
}

const counts = {};
const lastSequence = {};
let lastStatus;
for await (const message of reader.readMessages()) {
  const channel = reader.channelsById.get(message.channelId);
  const msg = readers.get(message.channelId).readMessage(message.data);
  counts[channel.topic] = (counts[channel.topic] ?? 0) + 1;
  check(message.sequence > (lastSequence[channel.topic] ?? 0), `${channel.topic}: sequence`);
  lastSequence[channel.topic] = message.sequence;
  if (channel.topic.endsWith("/status")) {
    check(typeof msg.frames_published === "bigint", `${channel.topic}: frames_published`);
    expectEqual(msg.latencies.map((l) => l.stage).join(","),
                "receive,assemble,filter,publish,end_to_end", `${channel.topic}: latencies`);
    expectEqual(msg.frame_id, frameId, `${channel.topic}: frame_id`);
    lastStatus = msg;
    continue;
  }
  expectEqual(msg.header.frame_id, frameId, `${channel.topic}: frame_id`);
  const stampNs = BigInt(msg.header.stamp.sec) * 1000000000n + BigInt(msg.header.stamp.nanosec);
  expectEqual(message.publishTime, stampNs, `${channel.topic}: publish time vs header.stamp`);
  expectEqual(msg.point_step, 28, `${channel.topic}: point_step`);
  expectEqual(msg.row_step, msg.width * 28, `${channel.topic}: row_step`);
  expectEqual(msg.data.length, msg.height * msg.row_step, `${channel.topic}: data length`);
  expectEqual(msg.fields.map((f) => f.name).join(","), "x,y,z,intensity,ring,t,snow_prob",
              `${channel.topic}: fields`);
}

const record = summary.record;
const total = Object.values(counts).reduce((a, b) => a + b, 0);
expectEqual(Object.keys(counts).sort(), [...topics].sort(), "recorded topics");
expectEqual(total, record.messages, "messages read vs recorded");
expectEqual(Number(reader.statistics.messageCount), total, "statistics message count");
// Every published cloud was either recorded or counted as dropped.
const clouds = topics.filter((t) => !t.endsWith("/status"));
const cloudsRead = clouds.reduce((a, t) => a + counts[t], 0);
expectEqual(cloudsRead, record.clouds, "clouds read vs recorded");
expectEqual(cloudsRead + record.clouds_dropped, clouds.length * summary.frames_published,
            "clouds recorded + dropped vs published");
const status = topics.find((t) => t.endsWith("/status"));
if (status !== undefined && record.dropped === record.clouds_dropped) {
  expectEqual(Number(lastStatus.frames_published), summary.frames_published,
              "the last status vs the run's totals");
}
console.log(JSON.stringify({ file, chunks: reader.chunkIndexes.length, counts,
                             dropped: record.dropped }));
