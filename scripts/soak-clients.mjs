// scripts/soak-clients.mjs — dashboard clients for scripts/soak: N Foxglove WebSocket clients
// (@foxglove/ws-protocol, as the page and Foxglove use it) that subscribe to every advertised
// channel and read for S seconds. A client whose connection drops, errs or hears an error status
// counts an error and reconnects. Prints one JSON line: clients, messages, bytes, errors,
// reconnects, and the error texts (the first few).
//
//   node scripts/soak-clients.mjs PORT CLIENTS SECONDS
import { createRequire } from "node:module";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const require = createRequire(join(dirname(fileURLToPath(import.meta.url)), "..", "web", "package.json"));
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const [port, n, seconds] = process.argv.slice(2).map(Number);
if (!port || !n || !seconds) {
  console.error("usage: node scripts/soak-clients.mjs PORT CLIENTS SECONDS");
  process.exit(2);
}
const end = Date.now() + seconds * 1000;
const totals = { clients: n, messages: 0, bytes: 0, errors: 0, reconnects: 0, error_texts: [] };
const fail = (why) => {
  totals.errors++;
  if (totals.error_texts.length < 10) totals.error_texts.push(why);
};

function connect(i) {
  if (Date.now() >= end) return;
  const ws = new WebSocket(`ws://127.0.0.1:${port}/`, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
  const client = new FoxgloveClient({ ws });
  let closing = false;
  client.on("advertise", (list) => { for (const ch of list) client.subscribe(ch.id); });
  client.on("message", ({ data }) => { totals.messages++; totals.bytes += data.byteLength; });
  client.on("status", (s) => { if (s.level >= 2) fail(`client ${i}: status ${s.message}`); });
  client.on("error", (e) => { if (!closing) fail(`client ${i}: ${e?.message ?? e}`); });
  client.on("close", () => {
    if (closing) return;
    fail(`client ${i}: connection closed by the server`);
    totals.reconnects++;
    setTimeout(() => connect(i), 500);
  });
  const t = setTimeout(() => { closing = true; client.close(); }, Math.max(0, end - Date.now()));
  t.unref?.();
}
for (let i = 0; i < n; i++) connect(i);
setTimeout(() => {
  console.log(JSON.stringify(totals));
  process.exit(0);
}, seconds * 1000 + 1500);
