// node check_wire.mjs POINTS_DIR STATUS_DIR MSG_DIR
// Decodes the payloads `lidar-denoise echo --raw` kept (NNNNNN.cdr, as they came off DDS)
// with Foxglove's ROS 2 deserializer: clouds with the official sensor_msgs/msg/PointCloud2
// definition, status with rt/msg's .msg text of its IDL. Every field must equal echo's own
// decoding of the same sample (NNNNNN.json), and the valid points echo wrote (NNNNNN.bin).
import { readdir, readFile } from "node:fs/promises";
import path from "node:path";
import { check, expectCloudMatches, expectEqual, officialReader, textReader, validPoints }
  from "./ros2_decode.mjs";

const [pointsDir, statusDir, msgDir] = process.argv.slice(2);

async function samples(dir) {
  const names = (await readdir(dir)).filter((n) => n.endsWith(".cdr")).sort();
  check(names.length > 0, `${dir}: no .cdr samples`);
  return Promise.all(names.map(async (n) => {
    const stem = path.join(dir, n.slice(0, -4));
    return { stem, cdr: new Uint8Array(await readFile(`${stem}.cdr`)),
             view: JSON.parse(await readFile(`${stem}.json`, "utf8")) };
  }));
}

async function msgText(root, dependencies) {
  const read = (name) => readFile(path.join(msgDir, name.replace("/", "/msg/") + ".msg"), "utf8");
  let text = await read(root);
  for (const d of dependencies) text += `${"=".repeat(80)}\nMSG: ${d}\n${await read(d)}`;
  return text;
}

const clouds = officialReader("sensor_msgs/PointCloud2");
let points = 0;
for (const s of await samples(pointsDir)) {
  const msg = clouds.readMessage(s.cdr);
  expectCloudMatches(msg, s.view, s.stem);
  const bin = new Uint8Array(await readFile(`${s.stem}.bin`));
  const decoded = validPoints(msg);
  expectEqual(decoded.byteLength, bin.byteLength, `${s.stem}: valid points bytes`);
  check(Buffer.from(decoded.buffer).equals(Buffer.from(bin)), `${s.stem}: point values differ`);
  points += decoded.length / 4;
}

const status = textReader(await msgText("ldn/PipelineStatus",
                                        ["builtin_interfaces/Time", "ldn/StageLatency"]));
let statuses = 0;
for (const s of await samples(statusDir)) {
  const msg = status.readMessage(s.cdr);
  for (const [key, expected] of Object.entries(s.view)) {
    let actual = msg[key];
    if (typeof actual === "bigint") actual = Number(actual);
    if (key === "latencies") {
      actual = actual.map((l) => ({ ...l, samples: Number(l.samples) }));
      // float32 values: echo printed them as float, Foxglove widens them to double
      actual = actual.map((l) => ({ ...l, p50_ms: Math.fround(l.p50_ms),
                                    p99_ms: Math.fround(l.p99_ms), max_ms: Math.fround(l.max_ms) }));
      expected.forEach((l) => Object.assign(l, { p50_ms: Math.fround(l.p50_ms),
        p99_ms: Math.fround(l.p99_ms), max_ms: Math.fround(l.max_ms) }));
    }
    expectEqual(actual, expected, `${s.stem}: ${key}`);
  }
  expectEqual(Object.keys(msg).sort(), Object.keys(s.view).sort(), `${s.stem}: field names`);
  ++statuses;
}
console.log(JSON.stringify({ points_dir: pointsDir, points, statuses }));
