// Connects to armlab's live Foxglove view (`armlab run … --foxglove ADDR`) with Foxglove's own
// client library (@foxglove/ws-protocol), subscribes to every channel the server advertises,
// decodes each message by the schema the server sent (protobuf through protobufjs, or JSON),
// and after SECONDS prints one JSON object: the server's name and, per topic, its schema,
// encoding, message count and its last messages decoded (bytes as base64).
//
// usage: node live_client.js ws://127.0.0.1:8765 SECONDS
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");
const protobuf = require("protobufjs");
const descriptor = require("protobufjs/ext/descriptor");

const [url, secondsArg] = process.argv.slice(2);
const seconds = Number(secondsArg || "5");
if (!url || !(seconds > 0)) {
  console.error("usage: node live_client.js ws://HOST:PORT SECONDS");
  process.exit(2);
}

// How many decoded messages each topic keeps (its last ones).
const KEEP = { "/tf": 400, "/joints": 400, "/arm/state": 400 };
const KEEP_DEFAULT = 3;

// The SDK's server speaks the Foxglove WebSocket protocol as "foxglove.sdk.v1".
const ws = new WebSocket(url, ["foxglove.sdk.v1"]);
const client = new FoxgloveClient({ ws });
const channels = new Map(); // channel id -> { topic, schemaName, encoding, decode }
const bySubscription = new Map(); // subscription id -> channel
const topics = {};
let serverName = null;
let nextSub = 0;

function decoderFor(ch) {
  if (ch.encoding === "json") {
    const text = new TextDecoder();
    return (bytes) => JSON.parse(text.decode(bytes));
  }
  if (ch.encoding === "protobuf") {
    const set = descriptor.FileDescriptorSet.decode(Buffer.from(ch.schema, "base64"));
    const root = protobuf.Root.fromDescriptor(set);
    const type = root.lookupType(ch.schemaName);
    return (bytes) =>
      type.toObject(type.decode(bytes), { longs: Number, enums: String, bytes: String, defaults: true });
  }
  throw new Error(`${ch.topic}: an encoding this client does not read: ${ch.encoding}`);
}

client.on("serverInfo", (info) => {
  serverName = info.name;
});
client.on("advertise", (advertised) => {
  for (const ch of advertised) {
    const entry = { topic: ch.topic, schemaName: ch.schemaName, encoding: ch.encoding, decode: decoderFor(ch) };
    channels.set(ch.id, entry);
    topics[ch.topic] = topics[ch.topic] || { schema: ch.schemaName, encoding: ch.encoding, count: 0, last: [] };
    const sub = client.subscribe(ch.id);
    bySubscription.set(sub, entry);
    nextSub += 1;
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const ch = bySubscription.get(subscriptionId);
  if (!ch) return;
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  const t = topics[ch.topic];
  t.count += 1;
  const msg = ch.decode(bytes);
  t.last.push({ log_time: Number(timestamp), msg });
  const keep = KEEP[ch.topic] || KEEP_DEFAULT;
  if (t.last.length > keep) t.last.shift();
});
client.on("error", (e) => {
  console.error(`live_client: ${e && e.message ? e.message : e}`);
  process.exit(3);
});
client.on("close", () => {
  finish();
});

let done = false;
function finish() {
  if (done) return;
  done = true;
  // Exit once the write is flushed: exiting at once cuts what a pipe has not taken yet.
  process.stdout.write(JSON.stringify({ server: serverName, subscriptions: nextSub, topics }) + "\n", () =>
    process.exit(0),
  );
}
setTimeout(() => {
  client.close();
  finish();
}, seconds * 1000);
