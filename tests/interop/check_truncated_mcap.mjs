// node check_truncated_mcap.mjs FILE.mcap FRAME_ID
// A recording whose writer was killed: @mcap/core's streaming reader must give every message
// of the complete chunks (CRCs checked), each decoding with Foxglove's ROS 2 deserializer, and
// then stop at the cut (an incomplete record) instead of reading garbage.
import { readFile } from "node:fs/promises";
import { McapStreamReader } from "@mcap/core";
import { decompress } from "fzstd";
import { check, expectEqual, textReader } from "./ros2_decode.mjs";

const [file, frameId] = process.argv.slice(2);
const bytes = new Uint8Array(await readFile(file));
const stream = new McapStreamReader({
  validateCrcs: true,
  decompressHandlers: { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) },
});
stream.append(bytes);
const schemas = new Map();
const readers = new Map();
const counts = {};
let messages = 0;
let footer = false;
for (let record; (record = stream.nextRecord()) !== undefined;) {
  if (record.type === "Schema") schemas.set(record.id, record);
  if (record.type === "Channel") {
    const schema = schemas.get(record.schemaId);
    readers.set(record.id, { topic: record.topic,
                             reader: textReader(new TextDecoder().decode(schema.data)) });
  }
  if (record.type === "Footer") footer = true;
  if (record.type !== "Message") continue;
  const { topic, reader } = readers.get(record.channelId);
  const msg = reader.readMessage(record.data);
  expectEqual(topic.endsWith("/status") ? msg.frame_id : msg.header.frame_id, frameId,
              `${topic}: frame_id`);
  if (!topic.endsWith("/status")) {
    expectEqual(msg.data.length, msg.height * msg.row_step, `${topic}: data length`);
  }
  counts[topic] = (counts[topic] ?? 0) + 1;
  ++messages;
}
check(!footer && !stream.done(), "the file is complete: the kill came too late");
check(messages > 0, "no complete chunk was read");
console.log(JSON.stringify({ file, bytes: bytes.byteLength, messages, counts }));
