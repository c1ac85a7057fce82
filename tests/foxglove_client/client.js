// A Foxglove WebSocket client made of Foxglove's own published pieces, for tests/test_foxglove.py:
// the reference protocol client (@foxglove/ws-protocol), its ROS 2 message definition parser
// (@foxglove/rosmsg) and CDR decoder (@foxglove/rosmsg2-serialization), the ones the Foxglove app
// decodes ros2msg channels with. Nothing of deadzone_es_ros is used here.
//
//   node client.js URL SUBPROTOCOL TOPIC...
//
// Connects to URL offering SUBPROTOCOL, subscribes to each TOPIC as soon as it is advertised and
// decodes every message with the channel's advertised schema. Prints one JSON line per event:
//   {"event":"advertise","topic":...,"encoding":...,"schemaName":...,"schemaEncoding":...}
//   {"event":"subscribed","topics":[...]}            (once every TOPIC is subscribed)
//   {"event":"message","topic":...,"timestamp":"<ns>","message":{...decoded...}}
//   {"event":"time","timestamp":"<ns>"}
// and exits 0 when the server closes the connection (1 on a decoding or connection error).
"use strict";

const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const WebSocket = require("ws");

const [url, subprotocol, ...wanted] = process.argv.slice(2);
if (!url || !subprotocol || wanted.length === 0) {
  process.stderr.write("usage: node client.js URL SUBPROTOCOL TOPIC...\n");
  process.exit(2);
}

function jsonValue(_key, value) {
  if (typeof value === "bigint") return value.toString();
  if (ArrayBuffer.isView(value)) return Array.from(value);
  return value;
}

function emit(record) {
  process.stdout.write(JSON.stringify(record, jsonValue) + "\n");
}

const client = new FoxgloveClient({ ws: new WebSocket(url, [subprotocol]) });
const bySubscription = new Map(); // subscription id -> {topic, reader}
const subscribed = new Set();

client.on("advertise", (channels) => {
  for (const channel of channels) {
    emit({
      event: "advertise",
      topic: channel.topic,
      encoding: channel.encoding,
      schemaName: channel.schemaName,
      schemaEncoding: channel.schemaEncoding,
    });
    if (!wanted.includes(channel.topic) || subscribed.has(channel.topic)) continue;
    if (channel.encoding !== "cdr" || channel.schemaEncoding !== "ros2msg") {
      process.stderr.write(`${channel.topic}: not a ROS 2 CDR channel (${channel.encoding}, ${channel.schemaEncoding})\n`);
      process.exit(1);
    }
    const reader = new MessageReader(parse(channel.schema, { ros2: true }));
    bySubscription.set(client.subscribe(channel.id), { topic: channel.topic, reader });
    subscribed.add(channel.topic);
    if (subscribed.size === wanted.length) emit({ event: "subscribed", topics: [...subscribed] });
  }
});

client.on("message", ({ subscriptionId, timestamp, data }) => {
  const sub = bySubscription.get(subscriptionId);
  if (!sub) return;
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  emit({ event: "message", topic: sub.topic, timestamp, message: sub.reader.readMessage(bytes) });
});

client.on("time", ({ timestamp }) => emit({ event: "time", timestamp }));
client.on("error", (error) => {
  process.stderr.write(`connection error: ${error && error.message ? error.message : error}\n`);
  process.exitCode = 1;
});
client.on("close", () => process.exit(process.exitCode || 0));
