// A Foxglove WebSocket client on the protocol's reference implementation
// (@foxglove/ws-protocol's FoxgloveClient, over `ws`): connects to a live
// `coordinator run --foxglove`, lists the advertised channels with their schemas, subscribes
// to every channel and prints one JSON object on stdout with what it saw.
//
//   node foxglove-client.mjs --url ws://127.0.0.1:8765 --robots a,b [--timeout-ms 120000]
//       ends once every robot's frames (ppc/<fleet>/viz/tf/<robot>) and state
//       (ppc/<fleet>/robot/<robot>/state) arrived, with the first message of each channel
//       (hex; JSON channels also parsed, and JSON Schemas given in full).
//   node foxglove-client.mjs --url ... --until-close
//       stays subscribed until the server closes (fleet-bench's connected client), then
//       prints the counts.
//
// The SDK's server speaks `foxglove.sdk.v1` (the legacy `foxglove.websocket.v1` framing
// under its new name), so the client offers that subprotocol.
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const SUBPROTOCOL = "foxglove.sdk.v1";

function args(argv) {
  const a = { url: null, robots: [], timeoutMs: 120000, untilClose: false };
  for (let i = 2; i < argv.length; i++) {
    const k = argv[i];
    if (k === "--url") a.url = argv[++i];
    else if (k === "--robots") a.robots = argv[++i].split(",").filter((s) => s.length > 0);
    else if (k === "--timeout-ms") a.timeoutMs = Number(argv[++i]);
    else if (k === "--until-close") a.untilClose = true;
    else throw new Error(`unknown argument ${k}`);
  }
  if (!a.url) throw new Error("--url is required");
  return a;
}

const opts = args(process.argv);
const out = { url: opts.url, subprotocol: null, server: null, channels: [], received: {}, connect_attempts: 0 };
const byId = new Map();
let done = false;

let client = null;

// Prints what was seen and leaves, closing the socket with a handshake first.
function finish(code, error) {
  if (done) return;
  done = true;
  if (error) out.error = String(error);
  process.stdout.write(JSON.stringify(out) + "\n", () => {
    if (client) client.close();
    setTimeout(() => process.exit(code), 300);
  });
}

function complete() {
  if (opts.robots.length === 0) return false;
  return opts.robots.every((r) =>
    Object.keys(out.received).some((t) => t.endsWith(`/viz/tf/${r}`)) &&
    Object.keys(out.received).some((t) => t.endsWith(`/robot/${r}/state`)),
  );
}

function onMessage({ subscriptionId, timestamp, data }) {
  const ch = byId.get(subscriptionId);
  if (!ch) return;
  const bytes = Buffer.from(data.buffer, data.byteOffset, data.byteLength);
  let r = out.received[ch.topic];
  if (!r) {
    r = out.received[ch.topic] = { count: 0, bytes: 0, first_log_time: String(timestamp), first_hex: bytes.toString("hex") };
    if (ch.encoding === "json") r.first_json = JSON.parse(bytes.toString("utf8"));
  }
  r.count += 1;
  r.bytes += bytes.length;
  if (!opts.untilClose && complete()) finish(0);
}

function connect() {
  out.connect_attempts += 1;
  FoxgloveClient.SUPPORTED_SUBPROTOCOL = SUBPROTOCOL;
  const ws = new WebSocket(opts.url, [SUBPROTOCOL]);
  client = new FoxgloveClient({ ws });
  let opened = false;
  client.on("open", () => {
    opened = true;
    out.subprotocol = ws.protocol;
  });
  client.on("serverInfo", (info) => {
    out.server = { name: info.name, capabilities: info.capabilities };
  });
  client.on("advertise", (channels) => {
    for (const c of channels) {
      const ch = { id: c.id, topic: c.topic, encoding: c.encoding, schemaName: c.schemaName, schemaEncoding: c.schemaEncoding, schemaBytes: c.schema.length };
      if (c.schemaEncoding === "jsonschema") ch.schema = JSON.parse(c.schema);
      out.channels.push(ch);
      const sub = client.subscribe(c.id);
      byId.set(sub, c);
    }
  });
  client.on("message", onMessage);
  client.on("error", (e) => {
    if (!opened) return; // retried on close
    finish(2, e);
  });
  client.on("close", () => {
    if (done) return;
    if (!opened) {
      setTimeout(connect, 100);
      return;
    }
    if (opts.untilClose) finish(0);
    else finish(3, "the server closed before every robot was seen");
  });
}

setTimeout(() => finish(4, `timed out after ${opts.timeoutMs} ms`), opts.timeoutMs);
connect();
