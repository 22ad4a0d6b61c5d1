// Dashboard load benchmark: overstepd walking (and perceiving, with --perception) with N Foxglove
// clients subscribed to every channel against the same run with none, alternated `--repeats`
// times in one invocation and printed side by side: control cycles, missed cycles, overruns, cycle
// time p99 / max and wake latency p99 (the loop's own histograms on /metrics, over the whole run
// of each daemon: every run starts the same way), WebSocket bytes per second per client (the
// server's count and what the clients received) and messages dropped by the bounded queues.
//   node web/bench/load.mjs [--clients 20] [--seconds 20] [--repeats 2] [--perception] [--no-realtime]
// The control thread runs SCHED_FIFO as shipped (walking.realtime: true) where the system permits
// it (see the daemon's log), SCHED_OTHER with --no-realtime.
// The clients run in this node process, on the same machine as overstepd (a browser elsewhere
// costs the robot's computer nothing but the sending).
import { createRequire } from "node:module";
import { cpus, loadavg } from "node:os";
import { Overstepd, freePort, sleep } from "../tests/overstepd.mjs";
const require = createRequire(import.meta.url);
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const arg = (name, def) => {
  const i = process.argv.indexOf(`--${name}`);
  return i > 0 ? Number(process.argv[i + 1]) : def;
};
const N = arg("clients", 20), SECONDS = arg("seconds", 20), REPEATS = arg("repeats", 2);
const PERCEPTION = process.argv.includes("--perception");
const REALTIME = !process.argv.includes("--no-realtime");

async function run(clients) {
  const d = new Overstepd({ port: await freePort(), perception: PERCEPTION, realtime: REALTIME });
  await d.start();
  const sched = /control loop running at 1 kHz \((SCHED_\w+)/.exec(d.log)?.[1] || "?";
  const conns = [];
  let bytes = 0;
  for (let i = 0; i < clients; i++) {
    const c = new FoxgloveClient({ ws: new WebSocket(`ws://127.0.0.1:${d.port}/`, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
    c.on("advertise", (chs) => chs.forEach((ch) => c.subscribe(ch.id)));
    c.on("message", ({ data }) => { bytes += data.byteLength + 13; });
    conns.push(c);
  }
  await sleep(1000);
  const metric = async (name, labels) => (await d.metric(name, labels)) ?? 0;
  const m0 = { missed: await metric("overstep_control_missed_cycles_total"), cycles: await metric("overstep_control_cycles_total"),
    overruns: await metric("overstep_control_overruns_total"), sent: await metric("overstep_ws_sent_bytes_total"),
    dropped: await metric("overstep_ws_messages_dropped_total") };
  bytes = 0;
  const load0 = loadavg()[0];
  await sleep(SECONDS * 1000);
  const r = {
    clients,
    cycles: (await metric("overstep_control_cycles_total")) - m0.cycles,
    missed: (await metric("overstep_control_missed_cycles_total")) - m0.missed,
    overruns: (await metric("overstep_control_overruns_total")) - m0.overruns,
    cycle_p99_us: Math.round((await metric("overstep_control_cycle_time_seconds", 'quantile="0.99"')) * 1e7) / 10,
    cycle_max_us: Math.round((await metric("overstep_control_cycle_time_seconds", 'quantile="1"')) * 1e7) / 10,
    wake_p99_us: Math.round((await metric("overstep_control_wake_latency_seconds", 'quantile="0.99"')) * 1e7) / 10,
    sent_kB_s_client: clients ? Math.round(((await metric("overstep_ws_sent_bytes_total")) - m0.sent) / SECONDS / clients / 100) / 10 : 0,
    recv_kB_s_client: clients ? Math.round(bytes / SECONDS / clients / 100) / 10 : 0,
    dropped: (await metric("overstep_ws_messages_dropped_total")) - m0.dropped,
    load: `${load0.toFixed(1)}..${loadavg()[0].toFixed(1)}`,
    sched,
  };
  for (const c of conns) c.close();
  await d.stop();
  d.cleanup();
  return r;
}

const rows = [];
for (let k = 0; k < REPEATS; k++) {
  rows.push(await run(0));
  rows.push(await run(N));
}
console.log(`dashboard load: ${SECONDS} s walking per run${PERCEPTION ? " with perception (2 Hz)" : ""}, ` +
  `${cpus().length} CPUs (cycle quantiles: each run's whole loop; load: 1-min load average at the window's start..end)`);
console.table(rows);
