// Dashboard load benchmark: overstepd walking with N Foxglove clients subscribed to every channel
// against the same run with none. Prints control missed cycles, cycle time p99 and wake latency
// p99 (the loop's own histograms, /metrics) side by side, and bytes per second per client.
//   node web/bench/load.mjs [--clients 20] [--seconds 20]
import { createRequire } from "node:module";
import { Overstepd, freePort, sleep } from "../tests/overstepd.mjs";
const require = createRequire(import.meta.url);
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const arg = (name, def) => {
  const i = process.argv.indexOf(`--${name}`);
  return i > 0 ? Number(process.argv[i + 1]) : def;
};
const N = arg("clients", 20), SECONDS = arg("seconds", 20);

async function run(clients) {
  const d = new Overstepd({ port: await freePort() });
  await d.start();
  const conns = [];
  let bytes = 0;
  for (let i = 0; i < clients; i++) {
    const c = new FoxgloveClient({ ws: new WebSocket(`ws://127.0.0.1:${d.port}/`, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
    c.on("advertise", (chs) => chs.forEach((ch) => c.subscribe(ch.id)));
    c.on("message", ({ data }) => { bytes += data.byteLength + 13; });
    conns.push(c);
  }
  await sleep(1000);
  const m0 = { missed: await d.metric("overstep_control_missed_cycles_total"), cycles: await d.metric("overstep_control_cycles_total"), sent: (await d.metric("overstep_ws_sent_bytes_total")) ?? 0, dropped: (await d.metric("overstep_ws_messages_dropped_total")) ?? 0 };
  bytes = 0;
  await sleep(SECONDS * 1000);
  const r = {
    clients,
    cycles: (await d.metric("overstep_control_cycles_total")) - m0.cycles,
    missed: (await d.metric("overstep_control_missed_cycles_total")) - m0.missed,
    cycle_p99_us: (await d.metric("overstep_control_cycle_time_seconds", 'quantile="0.99"')) * 1e6,
    cycle_max_us: (await d.metric("overstep_control_cycle_time_seconds", 'quantile="1"')) * 1e6,
    wake_p99_us: (await d.metric("overstep_control_wake_latency_seconds", 'quantile="0.99"')) * 1e6,
    server_bytes_per_s_per_client: clients ? ((await d.metric("overstep_ws_sent_bytes_total")) - m0.sent) / SECONDS / clients : 0,
    received_bytes_per_s_per_client: clients ? bytes / SECONDS / clients : 0,
    dropped: ((await d.metric("overstep_ws_messages_dropped_total")) ?? 0) - m0.dropped,
  };
  for (const c of conns) c.close();
  await d.stop();
  d.cleanup();
  return r;
}

const none = await run(0);
const loaded = await run(N);
console.log(`dashboard load: ${SECONDS} s walking each (cycle quantiles are over the whole run)`);
console.table([none, loaded]);
