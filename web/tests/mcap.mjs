// overstepd's MCAP recording (dashboard.mcap) read back with @mcap/core: the indexed reader (as
// Foxglove opens a file) finds every channel and yields messages in time order; the stream reader
// checks every CRC front to back.
import { execFileSync } from "node:child_process";
import { mkdtempSync, readFileSync, rmSync, statSync } from "node:fs";
import { tmpdir } from "node:os";
import { open } from "node:fs/promises";
import { join } from "node:path";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";

async function indexedReader(file) {
  const fh = await open(file, "r");
  const readable = {
    size: async () => BigInt((await fh.stat()).size),
    read: async (offset, length) => {
      const buf = Buffer.alloc(Number(length));
      await fh.read(buf, 0, Number(length), Number(offset));
      return buf;
    },
  };
  return { reader: await McapIndexedReader.Initialize({ readable }), close: () => fh.close() };
}

export function mcapTests({ Overstepd, freePort, until, sleep, root, test, assert }) {
  test("overstep walk --mcap records the walk with every step's integrated cost", async () => {
    const dir = mkdtempSync(join(tmpdir(), "overstep-walk-mcap-"));
    try {
      const file = join(dir, "walk.mcap");
      const overstep = join(process.env.OVERSTEP_BUILD_DIR || join(root, "build"), "daemon", "overstep");
      execFileSync(overstep, ["walk", "--scene", join(root, "config/scenes/flat_floor.yaml"), "--goal", "0.6,0,0", "--mcap", file],
        { stdio: "ignore", timeout: 300000 });
      const { reader, close } = await indexedReader(file);
      const counts = new Map();
      const steps = [];
      for await (const m of reader.readMessages()) {
        const topic = reader.channelsById.get(m.channelId).topic;
        counts.set(topic, (counts.get(topic) || 0) + 1);
        if (topic === "/overstep/steps") steps.push(JSON.parse(new TextDecoder().decode(m.data)));
      }
      await close();
      for (const t of ["/robot/collision_model", "/tf", "/robot/balance", "/plan/footsteps", "/overstep/costs", "/overstep/steps", "/scene/step_surfaces"]) {
        assert.ok(counts.get(t) > 0, `messages on ${t}`);
      }
      assert.ok(steps.length >= 2, `steps: ${steps.length}`);
      steps.forEach((s, k) => {
        assert.equal(s.step, k);
        assert.ok(s.duration > 0 && s.cost > 0, JSON.stringify(s));
        assert.ok(typeof s.predicted_planned === "number" && typeof s.predicted_run === "number");
        assert.ok(s.evaluation_attempts >= 1 && s.evaluation_budget > 0);
      });
    } finally {
      rmSync(dir, { recursive: true, force: true });
    }
  });


  test("overstepd records every channel to MCAP, readable by @mcap/core", async () => {
    const d = new Overstepd({ port: await freePort(), mcap: true, perception: true });
    const file = d.mcap;
    try {
      await d.start();
      // Every channel has something to say once a step is walked and perception published: wait.
      await until("a step walked", async () => (await d.metric("overstep_walk_steps_completed_total")) >= 1, 120000, 200);
      await until("perception snapshots", async () => (await d.metric("overstep_perception_snapshots_total")) >= 3, 60000, 200);
      await sleep(2500);
      // The page's replay source: the folder of dashboard.mcap, the file being written included.
      const list = await (await fetch(d.url("/api/recordings"))).json();
      assert.deepEqual(list.recordings.map((r) => [r.name, r.recording_now]), [["recording.mcap", true]]);
      const part = await fetch(d.url("/api/recording?name=recording.mcap"));
      assert.equal(part.status, 200);
      assert.ok((await part.arrayBuffer()).byteLength > 8);
      for (const [q, code] of [["", 400], ["?name=..%2Fx.mcap", 400], ["?name=overstepd.yaml", 400], ["?name=nope.mcap", 404]]) {
        const r = await fetch(d.url(`/api/recording${q}`));
        assert.equal(r.status, code, q);
        assert.ok((await r.json()).error.length > 10);
      }
      assert.equal(await d.stop(), 0, d.log);
      assert.ok(statSync(file).size > 1000);

      const fh = await open(file, "r");
      const readable = {
        size: async () => BigInt((await fh.stat()).size),
        read: async (offset, length) => {
          const buf = Buffer.alloc(Number(length));
          await fh.read(buf, 0, Number(length), Number(offset));
          return buf;
        },
      };
      const reader = await McapIndexedReader.Initialize({ readable });
      const topics = [...reader.channelsById.values()].map((c) => c.topic).sort();
      for (const t of ["/robot/collision_model", "/tf", "/robot/balance", "/scene/obstacles", "/scene/step_surfaces", "/plan/footsteps", "/overstep/costs", "/overstep/timing", "/overstep/status",
        "/overstep/steps", "/perception/obstacles", "/perception/step_surfaces", "/perception/camera", "/perception/depth"]) {
        assert.ok(topics.includes(t), `channel ${t} in ${topics}`);
      }
      for (const c of reader.channelsById.values()) {
        assert.equal(c.messageEncoding, "json");
        assert.equal(reader.schemasById.get(c.schemaId).encoding, "jsonschema");
      }
      const counts = new Map();
      let last = 0n;
      for await (const m of reader.readMessages()) {
        assert.ok(m.logTime >= last, "log-time order");
        last = m.logTime;
        const topic = reader.channelsById.get(m.channelId).topic;
        counts.set(topic, (counts.get(topic) || 0) + 1);
        JSON.parse(new TextDecoder().decode(m.data));
      }
      await fh.close();
      // ~2.5 s at 30 Hz: the robot channel has dozens of messages, the 1 Hz scene channels some.
      assert.ok(counts.get("/robot/collision_model") > 30, `robot messages: ${counts.get("/robot/collision_model")}`);
      for (const t of topics) assert.ok(counts.get(t) > 0, `messages on ${t}`);
      const total = [...counts.values()].reduce((a, b) => a + b, 0);
      assert.equal(reader.statistics.messageCount, BigInt(total));

      const stream = new McapStreamReader({ validateCrcs: true });
      stream.append(readFileSync(file));
      let n = 0, dataEnd = false;
      for (let r; (r = stream.nextRecord()); ) {
        if (r.type === "Message") n++;
        if (r.type === "DataEnd") dataEnd = true;
      }
      assert.ok(stream.done(), "stream reader reached the footer and magic");
      assert.ok(dataEnd);
      assert.equal(BigInt(n), reader.statistics.messageCount);
    } finally {
      await d.stop();
      d.cleanup();
    }
  });
}
